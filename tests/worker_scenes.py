"""Recorded patrols for the worker tests: rendered stations of the test layout's machine M1, written as a
real MJPG AVI (cv2.VideoWriter) and a matching patrol plan."""

from __future__ import annotations

import functools
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from app.core.vision.camera import save_calibration
from app.simulation.shop import EPOCH_S, SimulatedSpindle, camera_frame, render_base, slot_bobbin, station_scene
from app.simulation.synth import bobbin_roi, hbvcam_truth

DISTANCE_MM, PITCH_MM = 620.0, 200.0
# Two stations of two stacked bobbins each: spindle -> true package radius (mm).
STATIONS = {"M1-A": {"M1-1": 80.0, "M1-2": 50.0}, "M1-B": {"M1-3": 100.0, "M1-4": 35.0}}
TRUTH = {sid: r for st in STATIONS.values() for sid, r in st.items()}
SETTLE, FRAMES = 1, 3


def _spindle(radius_mm: float) -> SimulatedSpindle:
    # A package frozen at radius_mm: empty_after_s so long that radius_at() is constant over a test.
    return SimulatedSpindle(core_radius_mm=19.0, full_radius_mm=radius_mm, package_height_mm=150.0,
                            empty_after_s=1e12, swap_s=0.0, phase_s=0.0, colour=(0.92, 0.90, 0.86))


@dataclass
class Recording:
    frames: dict[str, list[np.ndarray]]  # station -> settle + FRAMES camera frames

    def write_avi(self, path: Path, frozen_in: str | None = "M1-A") -> int:
        """The patrol as an MJPG AVI, stations in plan order, and its station manifest beside it
        (``<path>.stations.json``); ``frozen_in`` repeats one frame of that station (a stuck stream), which
        the worker must skip. Returns the number of frames written."""
        # OpenCV's own MJPEG encoder (fixed quality): a repeated frame is byte-identical in the file, as the
        # driver's repeated buffer is; FFmpeg's rate control would re-encode it differently.
        writer = cv2.VideoWriter(str(path), cv2.CAP_OPENCV_MJPEG, cv2.VideoWriter.fourcc(*"MJPG"), 30.0,
                                 (3840, 1080))
        assert writer.isOpened(), "OpenCV cannot write MJPG AVI here"
        stations: list[str] = []
        for station, frames in self.frames.items():
            for i, frame in enumerate(frames):
                writer.write(frame)
                stations.append(station)
                if station == frozen_in and i == SETTLE:
                    writer.write(frame)
                    stations.append(station)
        writer.release()
        write_manifest(path.with_name(path.name + ".stations.json"), stations)
        return len(stations)


def write_manifest(path: Path, stations: Sequence[str | None]) -> None:
    """A replay's station manifest: the station of every frame, in order (worker.sources.read_manifest)."""
    path.write_text(json.dumps({"frames": stations}))


@functools.cache
def make_recording(seed: int = 7) -> Recording:
    """The rendered patrol, made once per process (7-10 s of rendering; the fault scenarios and the worker tests
    each ask for it). Its frames are read-only, so that no caller can change another's copy."""
    cal = hbvcam_truth()
    rng = np.random.default_rng(seed)
    out = {}
    for k, (station, radii) in enumerate(STATIONS.items()):
        spindles = [_spindle(r) for r in radii.values()]
        base = render_base(cal, station_scene(spindles, EPOCH_S, DISTANCE_MM, PITCH_MM, seed=seed + k))
        out[station] = [camera_frame(base, rng) for _ in range(SETTLE + FRAMES)]
        for frame in out[station]:
            frame.flags.writeable = False
    return Recording(out)


def write_plan(folder: Path, replay: Path, trigger: dict[str, object] | None = None,
               camera: dict[str, object] | None = None) -> Path:
    """A patrol plan for the recording: the true calibration, one region per spindle."""
    cal = hbvcam_truth()
    save_calibration(cal, folder / "calib.yaml")
    stations = []
    for station, radii in STATIONS.items():
        views = []
        for slot, sid in enumerate(radii):
            b = slot_bobbin(_spindle(110.0), slot, len(radii), 110.0, DISTANCE_MM, PITCH_MM)
            views.append({"spindle": sid, "roi": list(bobbin_roi(b, cal, margin_px=30))})
        stations.append({"id": station, "spindles": views})
    doc = {
        "camera": {"id": "test-cam", "source": "replay", "replay_path": str(replay), "settle_frames": SETTLE,
                   **(camera or {})},
        "calibration": "calib.yaml",
        "trigger": trigger or {"mode": "timer", "interval_s": 0},
        "fusion": {"frames": FRAMES, "min_frames": 2, "max_spread_mm": 0.5},
        "stations": stations,
    }
    path = folder / "patrol.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


class InProcessFrames:
    """A recording handed over in the worker's own process, station by station, as a replay hands out the
    frames of the station it is at (``worker.runner.FrameSource``). For testing the worker directly; the
    supervised capture process has tests of its own (tests/test_worker.py)."""

    def __init__(self, recording: Recording) -> None:
        from app.core.vocabulary import CameraState

        self.recording = recording
        self.camera_state = CameraState.STARTING
        self.last_problem: str | None = None
        self.frames = 0
        self.skipped: dict[str, int] = {}
        self.restarts = 0
        self._last: float | None = None

    def start(self) -> None:
        from app.core.vocabulary import CameraState

        self.camera_state = CameraState.RUNNING

    def stop(self) -> None:
        from app.core.vocabulary import CameraState

        self.camera_state = CameraState.STOPPED

    def last_frame_at(self) -> float | None:
        return self._last

    def take(self, station: str, count: int, timeout_s: float, stop):  # type: ignore[no-untyped-def]
        import time

        from worker.capture import CapturedFrame

        shots = self.recording.frames.get(station, [])[SETTLE:SETTLE + count]  # the settle frames are skipped
        for i, frame in enumerate(shots):
            self._last = time.time()
            self.frames += 1
            yield CapturedFrame(request=0, station=station, captured_at=self._last, frame=frame, index=i)
