"""The capture child process (``capture_main``): it opens the camera, keeps a live camera's buffer fresh
between stations, and on a request for a station sends that many good frames (after ``settle_frames``),
skipping empty, truncated, flat and frozen ones, through a small queue. It stamps a shared clock at every
frame it reads. It speaks to its supervisor (``worker.capture.Capture``) in the typed messages below only.
"""

from __future__ import annotations

import queue
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.lifeline import die_with_parent
from worker.frames import frame_problem
from worker.plan import PatrolPlan
from worker.ring import FrameRing, Slot

MAX_READ_FAILURES = 30  # consecutive failed reads: the device is gone, start again


# -- supervisor to child (the control queue) ---------------------------------------------------------------

@dataclass(frozen=True)
class Want:
    """Send ``count`` good frames of ``station``, tagged with ``request``."""

    request: int
    station: str
    count: int


@dataclass(frozen=True)
class Stop:
    """Close the camera and end."""


# -- child to supervisor (the status queue) ----------------------------------------------------------------

@dataclass(frozen=True)
class Opened:
    description: str  # which device or recording


@dataclass(frozen=True)
class Skipped:
    reason: str  # "<reason>: <detail>"; the reason before the colon is what the heartbeat counts by


@dataclass(frozen=True)
class Failed:
    reason: str  # the camera cannot be opened or read
    # The station asked for when it failed (None: before any was asked): a failure at a station the worker has
    # since left says nothing of the one it is at now (``watchdog.decide``).
    station: str | None = None


@dataclass(frozen=True)
class Ended:
    reason: str  # a recording ran out: nothing more will come


StatusMessage = Opened | Skipped | Failed | Ended


@dataclass(frozen=True)
class CapturedFrame:
    request: int
    station: str | None  # the source's station of this frame (``FrameSource.frame_station``)
    captured_at: float  # unix time
    frame: NDArray[np.uint8]  # empty while the frame is in the shared-memory ring (``slot``)
    index: int = 0  # the source's position of this frame (a replay resumes after it)
    digest: bytes = b""  # ``frames.digest`` of the frame, for the frozen check across restarts
    slot: Slot | None = None  # where in the ring the frame is (``worker.ring``); None: it is ``frame`` itself


@dataclass(frozen=True)
class RingSpec:
    """The shared-memory ring the parent made for this child's frames (``worker.ring.FrameRing``)."""

    name: str
    slots: int
    slot_bytes: int


def capture_main(plan: PatrolPlan, control: Any, frames: Any, status: Any, clock: Any, start_at: int = 0,
                 ring_spec: RingSpec | None = None, parent_pid: int | None = None) -> None:
    """Entry point of the capture process. ``clock`` (shared double) gets the time of every good frame;
    ``start_at``: the source position to resume at (a replay after a restart); ``ring_spec``: the
    shared-memory ring to hand frames over in (without it, frames go through the queue themselves)."""
    die_with_parent(parent_pid=parent_pid)  # issue 13: an orphaned capture would keep the camera device open
    from worker.sources import EndOfRecording, SourceError, make_source

    cam = plan.camera
    ring = None
    try:
        if ring_spec is not None:
            ring = FrameRing.attach(ring_spec.name, ring_spec.slots, ring_spec.slot_bytes)
        source = make_source(plan, start_at)
        source.open()
    except SourceError as exc:
        status.put(Failed(str(exc)))
        return
    except Exception as exc:  # a source that cannot even be built is a failed start, not a dead worker
        status.put(Failed(f"{type(exc).__name__}: {exc}"))
        return
    status.put(Opened(source.description))
    settle = cam.settle_frames
    station: str | None = None
    request, wanted = 0, 0
    previous: bytes | None = None
    failures = 0
    try:
        while True:
            cmd = _newest(control, 0.2 if (wanted == 0 and source.on_demand and settle == 0) else 0)
            if isinstance(cmd, Stop):
                return
            if isinstance(cmd, Want):
                request, new_station, wanted = cmd.request, cmd.station, cmd.count
                if new_station != station:
                    station = new_station
                    source.set_station(station)
                    settle = cam.settle_frames
            if wanted == 0 or settle > 0:
                if source.on_demand and settle == 0:
                    clock.value = time.time()  # idle and healthy: nothing is asked of a replay or simulation
                    continue
                if source.skip():
                    clock.value = time.time()
                    settle, failures = max(settle - 1, 0), 0
                else:
                    failures += 1
                    if failures >= MAX_READ_FAILURES:
                        status.put(Failed(f"{failures} reads in a row failed (unplugged?)", station))
                        return
                continue
            frame = source.read()
            problem, previous_new = frame_problem(frame, cam.width, cam.height, previous)
            if frame is None:
                failures += 1
                if failures >= MAX_READ_FAILURES:
                    status.put(Failed(f"{failures} reads in a row failed (unplugged?)", station))
                    return
            if problem is not None:
                status.put(Skipped(problem))
                previous = previous_new or previous
                continue
            assert frame is not None
            previous, failures = previous_new, 0
            now = time.time()
            clock.value = now
            if source.frame_station != station:
                # Not this station's frame (a replay ran into the next station's frames): never hand it over
                # as this station's; seek to this station's next frames.
                status.put(Skipped(f"station: the frame was taken at {source.frame_station or 'no station'}, "
                                   f"not at {station}"))
                if station is not None:
                    source.set_station(station)
                continue
            if ring is not None and frame.nbytes <= ring.slot_bytes:
                item = CapturedFrame(request, station, now, _IN_RING, source.position - 1, previous_new or b"",
                                     ring.write(frame))
            else:
                item = CapturedFrame(request, station, now, frame, source.position - 1, previous_new or b"")
            _put_fresh(frames, item, clock)
            wanted -= 1
    except EndOfRecording as exc:
        status.put(Ended(str(exc)))
    except SourceError as exc:
        status.put(Failed(str(exc), station))
    finally:
        source.close()
        if ring is not None:
            ring.close()


def _newest(control: Any, timeout_s: float) -> Want | Stop | None:
    """The next command, waiting up to ``timeout_s`` for one; of several waiting, the newest Want, or Stop where
    one is among them. A Want is the worker's whole request, so a newer one replaces an older: the worker may
    have moved on to the next station while this process was still starting (fault scenario wrong_station in CI:
    the previous station's Want, for a station the replay never visited, failed the camera, and the next
    station's Want went with it)."""
    try:
        cmd = control.get(timeout=timeout_s) if timeout_s > 0 else control.get_nowait()
    except queue.Empty:
        return None
    while not isinstance(cmd, Stop):
        try:
            cmd = control.get_nowait()
        except queue.Empty:
            break
    return cmd


_IN_RING = np.empty((0,), np.uint8)  # the frame field of a frame handed over in the ring


def _put_fresh(frames: Any, item: CapturedFrame, clock: Any) -> None:
    """Hand a frame over; while the worker is busy measuring, keep the clock going (we are not stuck)."""
    while True:
        try:
            frames.put(item, timeout=0.5)
            return
        except queue.Full:
            clock.value = time.time()


