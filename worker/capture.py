"""The camera in a supervised child process (after Frigate's capture): it can hang or die without taking
the worker with it.

The child (``worker.capture_child.capture_main``) opens the source and sends a station's good frames on
request, stamping a shared clock at every frame it reads; the two speak in typed messages only. The parent
(``Capture``) runs a supervisor thread that applies the pure rules of ``worker.watchdog`` to that clock: a
camera that gives no frame for ``frame_timeout_s`` is killed and opened again, with exponential backoff
after failed starts. The worker never exits because of its camera.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import queue
import threading
import time
from collections import deque
from collections.abc import Iterator
from dataclasses import replace
from multiprocessing.context import SpawnProcess
from multiprocessing.sharedctypes import Synchronized
from typing import Any

from app.core.vocabulary import CameraState
from worker.capture_child import (
    CapturedFrame,
    Ended,
    Failed,
    Opened,
    RingSpec,
    Skipped,
    StatusMessage,
    Stop,
    Want,
    capture_main,
)
from worker.plan import PatrolPlan
from worker.ring import FrameRing
from worker.watchdog import Action, CaptureState, Policy, backoff_s, decide

log = logging.getLogger("yarn_margin.capture")

FRAME_QUEUE = 2  # frames in flight from the child: small, so a frame is never old when measured
RING_SLOTS = FRAME_QUEUE + 2  # shared-memory slots (worker.ring): the queued ones, one being put, one being read


FROZEN_WINDOW = 2  # a frame identical to one of the last this many handed over is frozen, across restarts


class Capture:
    """The parent side: start, supervise, restart and stop the capture process; take frames from it."""

    def __init__(self, plan: PatrolPlan, policy: Policy | None = None, shared_memory: bool = True) -> None:
        """``shared_memory``: hand frames over in a shared-memory ring (``worker.ring``); False, or where the
        ring cannot be made, through the frame queue itself."""
        self.plan = plan
        self._use_ring = shared_memory
        self.policy = policy or Policy()
        self._ctx = mp.get_context("spawn")  # no fork of a process with threads and OpenCV state
        self._lock = threading.Lock()
        self._proc: SpawnProcess | None = None
        self._control: Any = None
        self._frames: Any = None
        self._status: Any = None
        self._clock: Synchronized[float] = self._ctx.Value("d", 0.0)
        self._generation = 0
        self._state = CaptureState(running=False, opened_at=None, last_frame_at=None, failures=0,
                                   last_attempt_at=None)
        self._got_frame_since_start = False
        self.camera_state = CameraState.STARTING
        self.last_problem: str | None = None
        self.skipped: dict[str, int] = {}
        self.restarts = 0
        self.frames = 0  # good frames handed over since the start
        self._failure: str | None = None  # why the last start failed, without the retry schedule
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._supervise, name="capture-supervisor", daemon=True)
        self._request = 0
        self._station: str | None = None  # the station of the latest take(): a failure there is its failure
        # ... unless the failing child says it failed at another (``Failed.station``): the worker may have moved on
        # while the child still worked on the previous station's request.
        self._failed_station: str | None = None
        # Kept here, not in the child, so that they survive its restarts (issue 13: each restart let one
        # frozen frame through, and a replay started again at its first frame).
        self._recent: deque[bytes] = deque(maxlen=FROZEN_WINDOW)
        self._resume_at = 0
        self._handed_since_stall = True
        self._ring: FrameRing | None = None
        self._ring_warned = False

    # -- lifecycle --------------------------------------------------------------------------------
    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)
        with self._lock:
            self._kill()
        self._set_state(CameraState.STOPPED)

    def last_frame_at(self) -> float | None:
        return self._state.last_frame_at

    def _spawn(self, now: float) -> None:
        self._control = self._ctx.Queue()
        self._frames = self._ctx.Queue(maxsize=FRAME_QUEUE)
        self._status = self._ctx.Queue()
        self._clock.value = 0.0
        self._ring = self._make_ring()
        spec = None if self._ring is None else RingSpec(self._ring.name, self._ring.slots, self._ring.slot_bytes)
        proc = self._ctx.Process(target=capture_main, name="capture",
                                 args=(self.plan, self._control, self._frames, self._status, self._clock,
                                       self._resume_at, spec, os.getpid()),
                                 daemon=True)
        proc.start()
        self._proc = proc
        self._generation += 1
        self._got_frame_since_start = False
        self._failed_station = None
        self._state = CaptureState(running=True, opened_at=now, last_frame_at=self._state.last_frame_at,
                                   failures=self._state.failures, last_attempt_at=now)

    def _make_ring(self) -> FrameRing | None:
        """The shared-memory ring for the next child's frames; None (frames through the queue, slower) where
        shared memory cannot hold it, said once."""
        cam = self.plan.camera
        if not self._use_ring:
            return None
        slot_bytes = cam.width * cam.height * 3  # a decoded BGR frame
        try:
            return FrameRing.create(RING_SLOTS, slot_bytes)
        except OSError as exc:
            if not self._ring_warned:
                log.warning("camera %s: frames go through a pipe, not shared memory (%s MB in /dev/shm: %s); "
                            "give the container more with --shm-size", cam.id, RING_SLOTS * slot_bytes // 2**20, exc)
                self._ring_warned = True
            return None

    def _kill(self) -> None:
        proc = self._proc
        if proc is None:
            return
        if proc.is_alive():
            with contextlib.suppress(OSError, ValueError):
                self._control.put(Stop())
            proc.join(timeout=1.0)
        if proc.is_alive():
            proc.terminate()
            proc.join(timeout=2.0)
        if proc.is_alive():  # a read stuck in the driver ignores SIGTERM
            proc.kill()
            proc.join(timeout=2.0)
        for q in (self._control, self._frames, self._status):
            q.cancel_join_thread()
            q.close()
        if self._ring is not None:
            self._ring.close()  # the child is gone: nobody writes to it, and a frame still queued is dropped
            self._ring = None
        self._proc = None

    def _set_state(self, state: CameraState, problem: str | None = None) -> None:
        if state != self.camera_state:
            calm = state in (CameraState.RUNNING, CameraState.STARTING, CameraState.STOPPED)
            level = logging.INFO if calm else logging.WARNING
            log.log(level, "camera %s: %s%s", self.plan.camera.id, state, f" ({problem})" if problem else "")
        self.camera_state = state
        if problem:
            self.last_problem = problem

    # -- supervision ------------------------------------------------------------------------------
    def _supervise(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                self._tick(time.time())
            self._stop.wait(0.25)

    def _tick(self, now: float) -> None:
        ended = self._drain_status()
        if ended:
            return
        clock = float(self._clock.value)
        if self._proc is not None and clock > 0:
            self._state = CaptureState(True, self._state.opened_at, clock, 0, self._state.last_attempt_at)
            self._got_frame_since_start = True
            # A stalled camera is running again only once a good frame has been handed over: the clock also
            # ticks while an on-demand source idles, and a frozen one would flap between the two states.
            if self.camera_state != CameraState.RUNNING and (self.camera_state != CameraState.STALLED
                                                             or self._handed_since_stall):
                self._set_state(CameraState.RUNNING)
        if self._proc is not None and not self._proc.is_alive():
            self._mark_failed(now, self.last_problem or f"capture process exited ({self._proc.exitcode})")
        action = decide(self._state, now, self.policy, self._station)
        if action is Action.RESTART:
            if self._proc is not None:  # stuck: no frame for too long; restart at once (backoff is for failed opens)
                age = now - (self._state.last_frame_at or self._state.opened_at or now)
                self._kill()
                self.restarts += 1
                self._state = replace(self._state, failures=self._state.failures + 1)
                self._set_state(CameraState.STALLED, f"no frame for {age:.0f} s, restarting the capture")
                self._handed_since_stall = False
            self._spawn(now)
            # After a fault the state stays stalled or failed until a good frame comes: a restart is not a
            # recovery, and health must not see it starting between two stalls (issue 13).
            if self.camera_state not in (CameraState.RUNNING, CameraState.STALLED, CameraState.FAILED):
                self._set_state(CameraState.STARTING)
        elif action is Action.WAIT:
            wait = backoff_s(self._state.failures, self.policy) - (now - (self._state.last_attempt_at or now))
            # Built from the failure itself each time: the problem text must not grow with every tick
            # ("...; next attempt in 60 s; next attempt in 60 s", issue 13).
            self._set_state(CameraState.FAILED, f"{self._failure or 'camera failed'}; next attempt in {wait:.0f} s")

    def _mark_failed(self, now: float, problem: str) -> None:
        self._kill()
        failures = 0 if self._got_frame_since_start else self._state.failures + 1
        at = self._failed_station or self._station
        self._failed_station = None
        self._state = CaptureState(False, None, self._state.last_frame_at, max(failures, 1), now, at)
        self.last_problem = self._failure = problem
        self._set_state(CameraState.FAILED, problem)

    def _drain_status(self) -> bool:
        """Read the child's messages; True when the recording ended (nothing more to supervise)."""
        if self._status is None:
            return self.camera_state == CameraState.ENDED
        while True:
            try:
                message: StatusMessage = self._status.get_nowait()
            except (queue.Empty, OSError, ValueError, EOFError):
                return self.camera_state == CameraState.ENDED
            match message:
                case Opened(description):
                    log.info("camera %s opened: %s", self.plan.camera.id, description)
                case Skipped(reason):
                    self._skip(reason)
                case Failed(reason, station):
                    self.last_problem = reason
                    self._failed_station = station
                case Ended(reason):
                    self._kill()
                    self._state = CaptureState(False, None, self._state.last_frame_at, 0, None)
                    self._set_state(CameraState.ENDED, reason)
                    return True

    def _skip(self, text: str) -> None:
        """Count a skipped frame by its reason (the text before the colon) and say why."""
        reason = text.split(":", 1)[0]
        self.skipped[reason] = self.skipped.get(reason, 0) + 1
        self.last_problem = f"skipped a frame: {text}"
        log.warning("camera %s: skipped a frame: %s", self.plan.camera.id, text)

    # -- frames -----------------------------------------------------------------------------------
    def take(self, station: str, count: int, timeout_s: float, stop: threading.Event) -> Iterator[CapturedFrame]:
        """Up to ``count`` good frames of ``station`` (newer than this call), as they arrive; fewer when the
        camera gives nothing within ``timeout_s`` of the last frame or ``stop`` is set. A capture restarted
        meanwhile is asked again for what is still missing."""
        with self._lock:
            self._request += 1
            self._station = station
        request, remaining = self._request, count
        asked_generation = -1
        deadline = time.time() + timeout_s
        while remaining > 0 and not stop.is_set() and time.time() < deadline:
            with self._lock:
                if self.camera_state == CameraState.ENDED:
                    return
                generation, frames, control = self._generation, self._frames, self._control
                if self._proc is not None and generation != asked_generation:
                    control.put(Want(request, station, remaining))
                    asked_generation = generation
            if frames is None:
                stop.wait(0.2)
                continue
            try:
                item: CapturedFrame = frames.get(timeout=0.2)
            except (queue.Empty, OSError, ValueError, EOFError):
                continue
            if item.request != request:
                continue  # a frame asked for by an earlier station
            if item.slot is not None:
                with self._lock:  # copied out before the ring can go with a restart
                    if self._generation != generation or self._ring is None:
                        continue  # its child was stopped meanwhile, and its ring with it
                    item = replace(item, frame=self._ring.read(item.slot), slot=None)  # type: ignore[arg-type]
            self._resume_at = item.index + 1
            if item.station != station:  # the child checks this too; a reading under the wrong spindle is the worst
                with self._lock:
                    self._skip(f"station: the frame was taken at {item.station or 'no station'}, not at {station}")
                continue
            if item.digest and item.digest in self._recent:
                with self._lock:
                    self._skip("frozen: identical to a frame handed over before the capture restarted")
                continue
            if item.digest:
                self._recent.append(item.digest)
            self.frames += 1
            self._handed_since_stall = True
            remaining -= 1
            deadline = time.time() + timeout_s
            yield item
