"""Frames measured in processes of their own, side by side (issue 11: a worker that keeps up with the stream).

Why: measuring a frame's four boxes takes about 380 ms of one core, decoding it 20-55 ms. Measured in the worker's
own process, the second core of the robot's computer sits idle and the worker does about 2.5 frames/s. Here
``processes`` spawned processes each measure one frame at a time, so a station's frames are measured side by side.

How a frame gets there: the worker copies it into the next slot of a shared-memory ring (``worker.ring``, a
memcpy of 12 MB) and sends only the slot, the calibration, the boxes and the options (a few kB); the process
measures a view of the slot and returns the outcomes, one per box (a ``BobbinMeasurement`` or a
``VisionError``), as ``measure_rois`` does in-process. The ring has ``processes + 1`` slots and at most that
many frames are in flight; frames are collected in the order they were submitted, so a slot is written again
only after the frame before it in that slot has been measured (``submit`` refuses a frame beyond ``capacity``:
the caller collects the oldest first).

What can go wrong, and what happens:
- /dev/shm cannot hold the ring (a container's 64 MB default): ``start`` raises OSError and the worker measures
  in its own process (``worker.runner``), as before, with a warning.
- A measuring process dies (killed, out of memory): the frames in flight fail with ``MeasurerBroken`` and the pool
  is built again for the next frame; no outcome is ever attributed to a frame it was not measured on.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import multiprocessing as mp
import os
from collections import deque
from concurrent.futures import Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.core.vision.camera import StereoCalibration, split_side_by_side
from app.core.vision.errors import VisionError
from app.core.vision.localise import Roi
from app.core.vision.measure import BobbinMeasurement, MeasureOptions, measure_rois
from worker.ring import FrameRing, Slot

log = logging.getLogger("yarn_margin.worker")

Outcome = BobbinMeasurement | VisionError


class MeasurerBroken(Exception):
    """A measuring process died while the frame was in flight: the frame has no outcome."""


@dataclass
class Ticket:
    """A frame in flight: its futures (one per group of boxes) and the boxes it was submitted with (in the order of
    its outcomes);
    ``lost`` once a measuring process died with it in flight."""

    futures: list[Future[list[Outcome]]]
    groups: list[list[int]]  # per future: the indices of the boxes it measures
    rois: tuple[Roi, ...]
    lost: bool = False


# -- the measuring process ------------------------------------------------------------------------
_ring: FrameRing | None = None


def _attach(parent_pid: int, name: str, slots: int, slot_bytes: int) -> None:
    """Each process's start: die with the worker (even by kill -9, ``app.lifeline``), attach to the ring, load the
    edge kernels (compiled once per machine, ``app.kernel_cache``)."""
    global _ring
    from app import kernel_cache
    from app.lifeline import die_with_parent

    die_with_parent(parent_pid=parent_pid)
    _keep_freed_memory()
    _ring = FrameRing.attach(name, slots, slot_bytes)
    with contextlib.suppress(Exception):  # a failed warm-up costs the first frame its compile, no more
        kernel_cache.warm_up()


M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)


def _keep_freed_memory() -> None:
    """Let glibc keep a frame's freed buffers for the next frame instead of handing them back to the system: each
    frame allocates about 100 MB of float planes, and faulting fresh pages in cost 4 of every 5 ms of a plane's
    conversion (docs/benchmarks.md, 2026-12-22). Nothing happens where there is no glibc."""
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(M_MMAP_THRESHOLD, 256 * 2**20)  # buffers up to 256 MB from the heap, not fresh mmaps
        libc.mallopt(M_TRIM_THRESHOLD, 1024 * 2**20)  # and the heap not trimmed below 1 GB of free space


def _ready() -> bool:
    """A process is up: imported, attached, its kernels loaded."""
    return _ring is not None


def _measure(slot: Slot, swap: bool, calib: StereoCalibration, rois: tuple[Roi, ...],
             options: MeasureOptions) -> list[Outcome]:
    """One frame's boxes measured on a view of its slot (nothing kept of it: the outcomes hold no pixels)."""
    assert _ring is not None, "the measuring process was not attached to its ring"
    frame: NDArray[np.uint8] = _ring.view(slot)  # type: ignore[assignment]  # the worker's frames are uint8
    left, right = split_side_by_side(frame, swap=swap)
    return measure_rois(left, right, calib, list(rois), options)


# -- the worker's side ----------------------------------------------------------------------------
class MeasurePool:
    """``processes`` measuring processes and their ring; built on the first frame (its size sizes the slots)
    or by ``start(frame_bytes)``, rebuilt after a process died."""

    def __init__(self, processes: int) -> None:
        if processes < 2:
            raise ValueError(f"a measuring pool needs at least 2 processes (got {processes}); with 1 the worker "
                             "measures in its own process")
        self.processes = processes
        self.capacity = processes + 1  # frames in flight: one waiting per busy process keeps none idle
        self._ctx = mp.get_context("spawn")  # no fork of a process with threads and OpenCV state
        self._executor: ProcessPoolExecutor | None = None
        self._ring: FrameRing | None = None
        self._in_flight: deque[Ticket] = deque()
        self._pings: list[Future[bool]] = []

    @property
    def started(self) -> bool:
        return self._executor is not None

    @property
    def ready(self) -> bool:
        """Started, and at least one process is up (a process starts in 1-3 s: imports, kernels). Until then the
        worker measures in its own process rather than wait."""
        if self._executor is None:
            return False
        if any(p.done() and not p.exception() for p in self._pings):
            return True
        if self._pings and all(p.done() for p in self._pings):  # every process failed to start
            problem = self._pings[0].exception()
            log.error("the measuring processes did not start (%s: %s); measuring in the worker's process, and "
                      "trying again after the next station", type(problem).__name__, problem)
            self.stop()
        return False

    def wait_ready(self, timeout_s: float) -> bool:
        """Until every process is up (or ``timeout_s``); whether they are."""
        wait(self._pings, timeout=timeout_s)
        return self._executor is not None and all(p.done() and not p.exception() for p in self._pings)

    def start(self, frame_bytes: int) -> None:
        """Create the ring for frames of ``frame_bytes`` and spawn the processes. OSError where shared memory
        cannot hold the ring."""
        self.stop()
        self._ring = FrameRing.create(self.capacity, frame_bytes)
        self._executor = ProcessPoolExecutor(self.processes, mp_context=self._ctx, initializer=_attach,
                                             initargs=(os.getpid(), self._ring.name, self.capacity, frame_bytes))
        # One ping per process: the executor spawns a process per task while none is idle, and runs each
        # process's initializer before its first task.
        self._pings = [self._executor.submit(_ready) for _ in range(self.processes)]
        log.info("measuring in %d processes (%d frames in flight, %d MB of shared memory)", self.processes,
                 self.capacity, self.capacity * frame_bytes // 2**20)

    def fits(self, frame: NDArray[np.uint8]) -> bool:
        """Whether ``frame`` fits the ring's slots (else ``submit`` builds the pool again, with nothing in flight)."""
        return self._ring is not None and frame.nbytes <= self._ring.slot_bytes

    def submit(self, frame: NDArray[np.uint8], swap: bool, calib: StereoCalibration, rois: list[Roi],
               options: MeasureOptions) -> Ticket:
        """Queue ``frame``'s boxes for measuring. The caller keeps at most ``capacity`` tickets uncollected
        (``result`` of the oldest first); a frame larger than the slots rebuilds the pool at its size."""
        if len(self._in_flight) >= self.capacity:
            raise RuntimeError(f"{self.capacity} frames already in flight: collect the oldest first")
        if self._executor is None or self._ring is None or frame.nbytes > self._ring.slot_bytes:
            if self._in_flight:
                raise RuntimeError("the pool cannot be rebuilt with frames in flight")
            self.start(frame.nbytes)
        assert self._executor is not None and self._ring is not None
        slot = self._ring.write(np.ascontiguousarray(frame))
        # The boxes dealt out to the processes (box i to group i mod n): a frame's boxes are measured side by side,
        # not only its frames, so a station of 5 frames does not wait 3 frames' time on 2 processes.
        n = min(self.processes, len(rois))
        groups = [list(range(i, len(rois), n)) for i in range(n)]
        futures = [self._executor.submit(_measure, slot, swap, calib, tuple(rois[k] for k in group), options)
                   for group in groups]
        ticket = Ticket(futures, groups, tuple(rois))
        self._in_flight.append(ticket)
        return ticket

    def result(self, ticket: Ticket) -> list[Outcome]:
        """The outcomes of the oldest frame in flight, ``ticket`` (one per box, in its order). Raises what
        ``measure_rois`` raised for the frame (a ``VisionError``), or ``MeasurerBroken``."""
        if ticket.lost:
            raise MeasurerBroken("a measuring process died while this frame was in flight")
        if not self._in_flight or self._in_flight[0] is not ticket:
            raise RuntimeError("tickets are collected in the order they were submitted")
        self._in_flight.popleft()
        outcomes: list[Outcome | None] = [None] * len(ticket.rois)
        try:
            for future, group in zip(ticket.futures, ticket.groups, strict=True):
                got = future.result()
                if len(got) != len(group):  # never pair outcomes with the wrong boxes
                    raise MeasurerBroken(f"{len(got)} outcomes for {len(group)} boxes")
                for k, outcome in zip(group, got, strict=True):
                    outcomes[k] = outcome
        except BrokenProcessPool as exc:
            self._broken()
            raise MeasurerBroken(f"a measuring process died: {exc}") from None
        done = [o for o in outcomes if o is not None]
        if len(done) != len(outcomes):
            raise MeasurerBroken(f"{len(outcomes) - len(done)} of {len(outcomes)} boxes have no outcome")
        return done

    def _broken(self) -> None:
        """A process died: every frame in flight is lost with it; the next ``submit`` builds the pool again."""
        log.error("a measuring process died; the %d frame(s) in flight are not measured and the processes are "
                  "started again", len(self._in_flight) + 1)
        for ticket in self._in_flight:
            ticket.lost = True
        self.stop()

    def stop(self) -> None:
        """Stop the processes and remove the ring. Frames still in flight are lost (the one being measured in
        each process is waited for, well under a second)."""
        executor, self._executor = self._executor, None
        self._pings = []
        for ticket in self._in_flight:
            ticket.lost = True
        self._in_flight.clear()
        if executor is not None:
            executor.shutdown(wait=True, cancel_futures=True)
        ring, self._ring = self._ring, None
        if ring is not None:
            ring.close()
