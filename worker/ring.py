"""Decoded frames handed from the capture process to the worker through shared memory (after Frigate).

Why: a decoded 3840x1080 frame is 12 MB. Through a ``multiprocessing`` queue it is pickled, written to a
pipe, read and unpickled: about 100 ms of a busy 2-core machine per frame (docs/benchmarks.md, worker
throughput), most of it on the worker's side, where the measurement waits. Here the child writes each frame
into the next of a few fixed slots of one shared-memory block and sends only the slot's number through the
queue; the worker copies the frame out when it takes it (a memcpy, a few ms) and the slot is free again.

Slots: the queue holds at most ``in_flight`` frames; one more is being written by the child while it waits
to put it, and one more is being copied out by the worker. ``in_flight + 2`` slots used in turn are never
overwritten while still wanted.

The parent creates the block (``FrameRing.create``) and removes it when the child is stopped; the child
attaches by name. The space is claimed at creation (``posix_fallocate``): a /dev/shm too small for it (a
container's default is 64 MB) fails there with a clear error, which the capture answers by falling back to
the queue, not later with a SIGBUS in the middle of a frame.
"""

from __future__ import annotations

import contextlib
import errno
import os
from dataclasses import dataclass
from multiprocessing import shared_memory

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Slot:
    """Where a frame is in the ring: its slot, shape and dtype."""

    index: int
    shape: tuple[int, ...]
    dtype: str


class FrameRing:
    """Fixed slots of ``slot_bytes`` in one shared-memory block; the child writes, the parent copies out."""

    def __init__(self, shm: shared_memory.SharedMemory, slots: int, slot_bytes: int, owner: bool) -> None:
        self._shm, self.slots, self.slot_bytes, self._owner = shm, slots, slot_bytes, owner
        self._next = 0

    @classmethod
    def create(cls, slots: int, slot_bytes: int) -> FrameRing:
        """A new block (the parent's); raises OSError where shared memory cannot hold it."""
        size = slots * slot_bytes
        shm_dir = "/dev/shm"  # where Linux keeps POSIX shared memory
        if os.path.isdir(shm_dir):
            st = os.statvfs(shm_dir)
            if st.f_bavail * st.f_frsize < size:  # asked before creating: a failed creation is noisy in 3.11
                raise OSError(errno.ENOSPC, f"{shm_dir} has {st.f_bavail * st.f_frsize // 2**20} MB free, the ring "
                              f"needs {size // 2**20} MB")
        shm = shared_memory.SharedMemory(create=True, size=size)
        try:
            fd = getattr(shm, "_fd", -1)
            if fd >= 0 and hasattr(os, "posix_fallocate"):
                os.posix_fallocate(fd, 0, size)  # claim the pages now: ENOSPC here, not SIGBUS on a write
        except OSError:
            shm.close()
            shm.unlink()
            raise
        return cls(shm, slots, slot_bytes, owner=True)

    @classmethod
    def attach(cls, name: str, slots: int, slot_bytes: int) -> FrameRing:
        """The child's view of the parent's block."""
        return cls(shared_memory.SharedMemory(name=name), slots, slot_bytes, owner=False)

    @property
    def name(self) -> str:
        return self._shm.name

    def write(self, frame: NDArray[np.generic]) -> Slot:
        """Put ``frame`` in the next slot (the child). A frame larger than a slot raises ValueError."""
        if frame.nbytes > self.slot_bytes:
            raise ValueError(f"a {frame.shape} {frame.dtype} frame ({frame.nbytes} bytes) does not fit a slot of "
                             f"{self.slot_bytes} bytes")
        index = self._next
        self._next = (self._next + 1) % self.slots
        view = np.ndarray(frame.shape, frame.dtype, buffer=self._shm.buf, offset=index * self.slot_bytes)
        view[...] = frame
        return Slot(index, tuple(frame.shape), str(frame.dtype))

    def view(self, slot: Slot) -> NDArray[np.generic]:
        """The frame in ``slot`` itself, not a copy (a measuring process, ``worker.measuring``): valid until the
        slot is written again, which its writer does only after the reader is done with it."""
        if not 0 <= slot.index < self.slots:
            raise ValueError(f"slot {slot.index} is not one of the ring's {self.slots}")
        return np.ndarray(slot.shape, np.dtype(slot.dtype), buffer=self._shm.buf, offset=slot.index * self.slot_bytes)

    def read(self, slot: Slot) -> NDArray[np.generic]:
        """A copy of the frame in ``slot`` (the parent): the slot may be written again once this returns."""
        return self.view(slot).copy()

    def close(self) -> None:
        """Let go of the block; the parent also removes it (a child's exit never does)."""
        with contextlib.suppress(BufferError, OSError):
            self._shm.close()
        if self._owner:
            with contextlib.suppress(FileNotFoundError):
                self._shm.unlink()
