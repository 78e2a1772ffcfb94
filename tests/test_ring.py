"""The shared-memory frame ring (worker/ring.py): real shared memory, a writer and a reader of one block."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from worker.ring import FrameRing, Slot


def test_frames_round_trip_through_the_slots_in_turn() -> None:
    ring = FrameRing.create(3, 64 * 48 * 3)
    try:
        child = FrameRing.attach(ring.name, 3, 64 * 48 * 3)  # the child's view, by name
        rng = np.random.default_rng(0)
        frames = [rng.integers(0, 256, (48, 64, 3), dtype=np.uint8) for _ in range(5)]
        slots = [child.write(f) for f in frames[:3]]
        assert [s.index for s in slots] == [0, 1, 2]
        assert all(np.array_equal(ring.read(s), f) for s, f in zip(slots, frames[:3], strict=True))
        copy = ring.read(slots[0])
        again = child.write(frames[3])  # the ring comes round: slot 0 again
        assert again.index == 0 and np.array_equal(ring.read(again), frames[3])
        assert np.array_equal(copy, frames[0]), "a frame read before its slot was written again stays as it was"
        grey = child.write(frames[4][:, :, 0])  # a smaller frame fits a slot too
        assert ring.read(grey).shape == (48, 64) and np.array_equal(ring.read(grey), frames[4][:, :, 0])
        child.close()
    finally:
        ring.close()
    assert not (Path("/dev/shm") / ring.name.lstrip("/")).exists(), "the parent's close removes the block"


def test_a_frame_too_large_or_a_slot_out_of_range_is_refused() -> None:
    ring = FrameRing.create(2, 100)
    try:
        with pytest.raises(ValueError, match="does not fit a slot of 100 bytes"):
            ring.write(np.zeros((11, 10), np.uint8))
        with pytest.raises(ValueError, match="slot 2 is not one of the ring's 2"):
            ring.read(Slot(2, (10,), "uint8"))
    finally:
        ring.close()


def test_a_ring_shared_memory_cannot_hold_fails_at_creation_and_leaves_nothing() -> None:
    """More than /dev/shm holds: refused at once (the capture then hands frames through its queue), not a
    SIGBUS at the first write."""
    before = set(Path("/dev/shm").iterdir())
    with pytest.raises(OSError, match="the ring needs"):
        FrameRing.create(4, 2**50)
    assert set(Path("/dev/shm").iterdir()) == before
