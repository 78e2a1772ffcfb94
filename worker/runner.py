"""The worker: at each station take frames, measure every spindle in view, fuse, queue, deliver.

Threads: the main thread runs stations (on a timer, or on arrivals announced over HTTP); the capture
supervisor (``worker.capture``) keeps the camera process alive; the sender (``worker.sender``) drains
the durable queue to the API and reports the heartbeat. SIGTERM or SIGINT ends the current station,
flushes what the API will take within ``flush_s`` and exits 0; what is left stays queued for next time.
"""

from __future__ import annotations

import collections
import json
import logging
import queue as queue_module
import signal
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any, Protocol

from pydantic import ValidationError

from app import kernel_cache
from app.contract import MeasurementCreate, WorkerHeartbeatCreate, iso_utc, reading_fields
from app.core.vision.camera import StereoCalibration, split_side_by_side
from app.core.vision.errors import VisionError
from app.core.vision.measure import BobbinMeasurement, MeasureOptions, measure_rois
from app.core.vocabulary import CameraState, Source
from worker.capture import Capture, CapturedFrame
from worker.fuse import fuse
from worker.measuring import MeasurePool, MeasurerBroken, Outcome, Ticket
from worker.plan import PatrolPlan, Station
from worker.queue import DurableQueue
from worker.sender import Sender
from worker.watchdog import Policy

log = logging.getLogger("yarn_margin.worker")

RECENT_ERRORS = 10
KERNELS_WAIT_S = kernel_cache.LOCK_WAIT_S + 120.0
"""The longest a station waits for the warm-up (its lock wait, then a compile on a loaded machine)."""


def _iso(t: float | None) -> str | None:
    """A unix time as the API writes times (``app.schemas.iso_utc``)."""
    return None if t is None else iso_utc(datetime.fromtimestamp(t, UTC))


class FrameSource(Protocol):
    """What the worker needs of a camera: ``worker.capture.Capture`` (a supervised process), or any source
    that hands over a station's frames in-process."""

    camera_state: CameraState
    last_problem: str | None
    frames: int
    skipped: dict[str, int]
    restarts: int

    def start(self) -> None: ...
    def stop(self) -> None: ...
    def last_frame_at(self) -> float | None: ...
    def take(self, station: str, count: int, timeout_s: float, stop: threading.Event) -> Iterator[CapturedFrame]: ...


class Delivery(Protocol):
    """What the worker needs of its way to the API: ``worker.sender.Sender``."""

    heartbeat: Callable[[], dict[str, Any]] | None
    queue_length: int
    api_problem: str | None
    delivered: int
    rejected: int

    def start(self) -> None: ...
    def wake(self) -> None: ...
    def stop(self, flush_s: float) -> int: ...


class Worker:
    """Runs the patrol with the collaborators it is given: the plan, the durable queue, a frame source and
    a delivery. ``Worker.assemble`` builds the real ones (a supervised capture process, the HTTP sender);
    tests give it an in-process source and run stations directly."""

    def __init__(self, plan: PatrolPlan, queue: DurableQueue, capture: FrameSource, sender: Delivery,
                 worker_id: str, patrols: int | None = None, flush_s: float = 10.0,
                 policy: Policy | None = None, measure_processes: int = 1) -> None:
        """``measure_processes``: frames measured side by side in that many processes of their own
        (``worker.measuring``); 1 measures in this process."""
        self.plan = plan
        self.worker_id = worker_id
        self.patrols = patrols
        self.flush_s = flush_s
        self.policy = policy or plan.camera.watchdog_policy()
        self.calibrations: dict[str, StereoCalibration] = plan.calibrations()  # bad files fail at start
        self.queue = queue
        self.queue_path = queue.path
        self.capture = capture
        self.sender = sender
        sender.heartbeat = self.heartbeat
        self.stop_event = threading.Event()
        self.arrivals: queue_module.Queue[str] = queue_module.Queue()
        self.last_station: str | None = None
        self.errors: collections.deque[str] = collections.deque(maxlen=RECENT_ERRORS)
        self.stations_done = 0
        self.measurements_queued = 0
        self.started_at = time.time()
        self._control: ThreadingHTTPServer | None = None
        self.options = MeasureOptions()
        self._kernels_ready = threading.Event()  # cleared while ``run``'s warm-up gets the edge search's kernels
        self._kernels_ready.set()
        self.measurer = MeasurePool(measure_processes) if measure_processes > 1 else None

    @classmethod
    def assemble(cls, plan: PatrolPlan, api_url: str, api_key: str | None, worker_id: str, queue_path: Path,
                 patrols: int | None = None, flush_s: float = 10.0, policy: Policy | None = None,
                 measure_processes: int = 1) -> Worker:
        """The worker as ``yarn-margin worker`` runs it: the camera in a supervised process
        (``worker.capture``), readings delivered over HTTP from the durable queue (``worker.sender``), frames
        measured in ``measure_processes`` processes (``YARN_MEASURE_PROCESSES``)."""
        policy = policy or plan.camera.watchdog_policy()
        return cls(plan, DurableQueue(queue_path), Capture(plan, policy),
                   Sender(api_url, api_key, worker_id, queue_path, policy=policy), worker_id, patrols, flush_s,
                   policy, measure_processes)

    # -- reporting --------------------------------------------------------------------------------
    def heartbeat(self) -> dict[str, Any]:
        state = self.capture.camera_state
        errors = list(self.errors)
        for problem in (self.capture.last_problem if state != CameraState.RUNNING else None, self.sender.api_problem):
            if problem and problem not in errors:
                errors.append(problem)
        last_frame = self.capture.last_frame_at()
        beat = WorkerHeartbeatCreate(
            last_frame_at=None if last_frame is None else datetime.fromtimestamp(last_frame, UTC),
            camera_state=state, queue_length=self.sender.queue_length, last_station=self.last_station,
            errors=[e[:500] for e in errors[-20:]], started_at=datetime.fromtimestamp(self.started_at, UTC),
            frames=self.capture.frames, skipped=dict(list(self.capture.skipped.items())[:16]),
            restarts=self.capture.restarts)
        return beat.model_dump(mode="json")

    def _error(self, text: str) -> None:
        log.warning("%s", text)
        self.errors.append(f"{_iso(time.time())} {text}")

    # -- running ----------------------------------------------------------------------------------
    def request_stop(self, *_: object) -> None:
        if not self.stop_event.is_set():
            log.info("stopping: finishing the current station and flushing the queue")
        self.stop_event.set()

    def run(self) -> int:
        """Run until stopped (or ``patrols`` patrols are done); returns the exit code."""
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, self.request_stop)
            signal.signal(signal.SIGINT, self.request_stop)
        trigger = self.plan.file.trigger
        log.info("worker %s: %d stations, camera %s (%s), trigger %s, queue %s (%d waiting)", self.worker_id,
                 len(self.plan.stations), self.plan.camera.id, self.plan.camera.source, trigger.mode,
                 self.queue_path, len(self.queue))
        self.sender.start()
        if self.patrols != 0:
            # The edge kernels compile on a machine's first run (5-7 s): meanwhile the camera opens.
            self._kernels_ready.clear()
            threading.Thread(target=self._warm_up_kernels, name="kernels-warm-up", daemon=True).start()
            self.capture.start()
        try:
            if self.patrols == 0:
                pass  # deliver what is queued, nothing else
            elif trigger.mode == "http":
                self._start_control()
                self._run_arrivals()
            else:
                self._run_timer(trigger.interval_s)
        finally:
            if self._control is not None:
                self._control.shutdown()
                self._control.server_close()
            self.capture.stop()
            if self.measurer is not None:
                self.measurer.stop()
            left = self.sender.stop(self.flush_s)
            self.queue.close()
        if left:
            log.warning("%d measurement(s) still queued in %s; they are delivered on the next start", left,
                        self.queue_path)
        log.info("worker %s stopped: %d stations, %d measurements queued this run, %d delivered, %d rejected",
                 self.worker_id, self.stations_done, self.measurements_queued, self.sender.delivered,
                 self.sender.rejected)
        return 3 if left and self.patrols is not None else 0  # forever-mode: what is left waits for next time

    def _start_measuring(self) -> None:
        """Spawn the measuring processes for frames of the camera's size. Done after the first station that had
        frames, not at the start: two processes importing (about 3 s of CPU) beside the API's start and the
        camera's first frames delayed `serve --demo`'s first readings by a second on two cores; until they are
        up, frames are measured in this process."""
        if self.measurer is None or self.measurer.started:
            return
        cam = self.plan.camera
        try:
            self.measurer.start(cam.width * cam.height * 3)  # a decoded BGR side-by-side frame
        except OSError as exc:
            self._measure_here(exc)

    def _measure_here(self, problem: OSError) -> None:
        """The measuring processes cannot be had (shared memory too small): every later frame is measured here."""
        if self.measurer is not None:
            self.measurer.stop()
        self.measurer = None
        log.warning("cannot measure in processes of their own (%s); measuring in the worker's process", problem)

    def _warm_up_kernels(self) -> None:
        try:
            log.info("%s", kernel_cache.warm_up(edges_ready=self._kernels_ready.set).describe())
        except Exception as exc:  # a failed warm-up costs the first station its compile, no more
            log.warning("edge kernels: warm-up failed (%s: %s); the first measurement compiles them",
                        type(exc).__name__, exc)
        finally:
            self._kernels_ready.set()

    def _await_kernels(self) -> None:
        """Until the warm-up has the edge search's kernels: measuring before that would compile them a second time,
        beside the process compiling them (``serve``'s warm-up) on a two-core machine. Bounded: the warm-up's lock
        wait and a compile."""
        deadline = time.monotonic() + KERNELS_WAIT_S
        while not self._kernels_ready.wait(0.5):
            if self.stop_event.is_set() or time.monotonic() > deadline:
                return

    def _run_timer(self, interval_s: float) -> None:
        patrol = 0
        while not self.stop_event.is_set() and (self.patrols is None or patrol < self.patrols):
            patrol += 1
            for station in self.plan.stations:
                if self.stop_event.is_set():
                    return
                started = time.time()
                self.run_station(station)
                if self.capture.camera_state == CameraState.ENDED:
                    self._error("the recording ended; no more stations")
                    return
                self.stop_event.wait(max(0.0, started + interval_s - time.time()))

    def _run_arrivals(self) -> None:
        while not self.stop_event.is_set():
            try:
                station_id = self.arrivals.get(timeout=0.5)
            except queue_module.Empty:
                continue
            station = self.plan.station(station_id)
            if station is not None:
                self.run_station(station)

    # -- one station ------------------------------------------------------------------------------
    def run_station(self, station: Station) -> int:
        """Measure the station's spindles over ``fusion.frames`` frames and queue one reading per spindle
        measured in enough frames. Returns the number queued."""
        fusion = self.plan.file.fusion
        self.last_station = station.id
        calib = self.calibrations[station.id]
        rois = self.plan.rois(station)
        readings: dict[str, list[BobbinMeasurement]] = {v.spindle: [] for v in station.spindles}
        reasons: dict[str, str] = {}
        tried = dict.fromkeys(readings, 0)
        # A spindle that failed in this many frames can no longer be measured in ``min_frames`` of them: its
        # region is not measured again at this station. Where no bobbin stands (an empty creel position), a
        # box costs up to ROI_PAIR_TRIES side pairs a frame (issue 11).
        give_up = fusion.frames - fusion.min_frames + 1
        times: list[float] = []
        frames = 0
        timeout = self.policy.frame_timeout_s + self.policy.startup_grace_s
        # Frames in flight in the measuring processes, oldest first: (the spindles measured, the ticket). Which
        # spindles a frame measures is decided when it is submitted, from the frames collected by then.
        in_flight: collections.deque[tuple[list[int], Ticket]] = collections.deque()

        def record(live: list[int], outcomes: list[Outcome]) -> None:
            for k, outcome in zip(live, outcomes, strict=True):
                view = station.spindles[k]
                tried[view.spindle] += 1
                if isinstance(outcome, VisionError):
                    reasons[view.spindle] = str(outcome)
                else:
                    readings[view.spindle].append(outcome)

        def collect_oldest() -> None:
            live, ticket = in_flight.popleft()
            assert self.measurer is not None
            try:
                record(live, self.measurer.result(ticket))
            except VisionError as exc:
                self._error(f"station {station.id}: frame not measurable: {exc}")
            except MeasurerBroken as exc:
                self._error(f"station {station.id}: frame not measured: {exc}")

        for item in self.capture.take(station.id, fusion.frames, timeout, self.stop_event):
            frames += 1
            times.append(item.captured_at)
            live = [k for k, view in enumerate(station.spindles)
                    if tried[view.spindle] - len(readings[view.spindle]) < give_up]
            if not live:
                continue
            self._await_kernels()
            pooled = self.measurer is not None and self.measurer.ready
            if pooled and self._submit(item.frame, calib, [rois[k] for k in live], live, in_flight, collect_oldest):
                continue
            try:
                left, right = split_side_by_side(item.frame, swap=self.plan.camera.swap_halves)
                outcomes = measure_rois(left, right, calib, [rois[k] for k in live], self.options)
            except VisionError as exc:
                self._error(f"station {station.id}: frame not measurable: {exc}")
                continue
            record(live, outcomes)
        while in_flight:
            collect_oldest()
        if frames:
            # Only once the camera delivers: started at a station that got none, the processes' imports land on the
            # next station's first seconds, when a restarting camera needs the CPU (tests/test_worker.py,
            # fault scenario wrong_station, whose camera limits are 5 s).
            self._start_measuring()
        if frames == 0:
            if not self.stop_event.is_set():
                self._error(f"station {station.id}: no frame from the camera ({self.capture.camera_state})")
            return 0
        measured_at = datetime.fromtimestamp(sorted(times)[len(times) // 2], UTC)
        queued = 0
        for view in station.spindles:
            client_id = f"{self.worker_id}:{uuid.uuid4().hex}"
            try:  # the API's own contract: what it would refuse is never queued
                fused = fuse(readings[view.spindle], frames, fusion.min_frames, fusion.max_spread_mm)
                if fused is None:
                    got = len(readings[view.spindle])
                    self._error(f"station {station.id}: spindle {view.spindle} measured in {got} of "
                                f"{tried[view.spindle]} frames tried of {frames} (need {fusion.min_frames}): "
                                f"{reasons.get(view.spindle, 'no reading')}")
                    continue
                reading = MeasurementCreate(client_id=client_id, spindle_id=view.spindle, measured_at=measured_at,
                                            source=Source.PATROL, camera_id=self.plan.camera.id, station=station.id,
                                            **reading_fields(fused.reading.model_dump()))
            except ValidationError as exc:
                self._error(f"station {station.id}: spindle {view.spindle}: reading not sent, the API would refuse "
                            f"it: {exc.errors()[0]['loc']}: {exc.errors()[0]['msg']}")
                continue
            if self.queue.put(client_id, reading.model_dump(mode="json")):
                queued += 1
        self.measurements_queued += queued
        self.stations_done += 1
        self.sender.wake()
        log.info("station %s: %d frames, %d of %d spindles queued (%d waiting)", station.id, frames, queued,
                 len(station.spindles), len(self.queue))
        return queued

    def _submit(self, frame: Any, calib: StereoCalibration, rois: list[Any], live: list[int],
                in_flight: collections.deque[tuple[list[int], Ticket]], collect_oldest: Callable[[], None]) -> bool:
        """Hand ``frame`` to the measuring processes (collecting the oldest frame first where they are full);
        False where they cannot be started (shared memory too small): the caller measures it here, and so
        does every later frame."""
        assert self.measurer is not None
        while in_flight and (len(in_flight) >= self.measurer.capacity or not self.measurer.fits(frame)):
            collect_oldest()  # a frame larger than the slots (never from one camera) rebuilds the pool: drained first
        try:
            ticket = self.measurer.submit(frame, self.plan.camera.swap_halves, calib, rois, self.options)
        except OSError as exc:
            while in_flight:
                collect_oldest()
            self._measure_here(exc)
            return False
        in_flight.append((live, ticket))
        return True

    # -- HTTP trigger -----------------------------------------------------------------------------
    def _start_control(self) -> None:
        trigger = self.plan.file.trigger
        worker = self

        class Handler(BaseHTTPRequestHandler):
            def _json(self, status: int, body: dict[str, Any]) -> None:
                data = json.dumps(body).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_POST(self) -> None:
                parts = self.path.strip("/").split("/")
                if len(parts) != 3 or parts[0] != "stations" or parts[2] != "arrive":
                    self._json(404, {"detail": f"no such endpoint: POST {self.path}; "
                                               "use POST /stations/{station_id}/arrive"})
                    return
                if worker.plan.station(parts[1]) is None:
                    self._json(404, {"detail": f"unknown station {parts[1]!r} (not in the patrol plan)"})
                    return
                worker.arrivals.put(parts[1])
                self._json(202, {"station": parts[1], "waiting": worker.arrivals.qsize()})

            def do_GET(self) -> None:
                if self.path.rstrip("/") != "/status":
                    self._json(404, {"detail": f"no such endpoint: GET {self.path}; use GET /status"})
                    return
                self._json(200, {"worker_id": worker.worker_id, **worker.heartbeat()})

            def log_message(self, format: str, *args: Any) -> None:
                log.debug("control: " + format, *args)

        self._control = ThreadingHTTPServer((trigger.control_host, trigger.control_port), Handler)
        threading.Thread(target=self._control.serve_forever, name="control", daemon=True).start()
        log.info("waiting for arrivals on http://%s:%d/stations/{id}/arrive", trigger.control_host,
                 self._control.server_address[1])
