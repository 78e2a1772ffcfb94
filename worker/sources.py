"""Frame sources: the HBVCAM over V4L2, a replayed recording, and the simulated shop.

Each runs inside the capture process (``worker.capture``). ``read()`` returns one side-by-side frame
(BGR, both eyes) or ``None`` for a frame that failed to decode; ``skip()`` advances without decoding
(used to let exposure settle and, for a live camera, to keep its buffer fresh between stations);
``EndOfRecording`` ends a replay that does not loop; ``SourceError`` means the device is gone.
"""

from __future__ import annotations

import time
import zlib
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np
from numpy.typing import NDArray

from app.vision.imageio import IMAGE_SUFFIXES
from worker.plan import Camera, PatrolPlan


class SourceError(Exception):
    """The camera or recording cannot be opened or read; the capture process restarts it later."""


class EndOfRecording(Exception):
    """A replay without loop has no more frames."""


class FrameSource(Protocol):
    description: str
    on_demand: bool  # True: frames are produced when asked (replay, simulated); False: a live stream

    def open(self) -> None: ...
    def read(self) -> NDArray[np.uint8] | None: ...
    def skip(self) -> bool: ...
    def set_station(self, station_id: str) -> None: ...
    def close(self) -> None: ...


class V4L2Source:
    """``cv2.VideoCapture(device, CAP_V4L2)`` with MJPG at the configured size and rate."""

    on_demand = False

    def __init__(self, camera: Camera) -> None:
        self.camera = camera
        self.description = f"V4L2 {camera.device} {camera.width}x{camera.height} MJPG @ {camera.fps:g} fps"
        self._cap: cv2.VideoCapture | None = None

    def open(self) -> None:
        cam = self.camera
        if not Path(cam.device).exists():
            raise SourceError(f"camera device {cam.device} does not exist (unplugged? check /dev/v4l/by-id/)")
        cap = cv2.VideoCapture(cam.device, cv2.CAP_V4L2)
        if not cap.isOpened():
            raise SourceError(f"cannot open {cam.device} (busy, no permission, or not a V4L2 capture device)")
        cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter.fourcc(*"MJPG"))
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, cam.width)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, cam.height)
        cap.set(cv2.CAP_PROP_FPS, cam.fps)
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 2)  # keep the newest frames, not a backlog
        if cam.exposure is not None:  # V4L2 through OpenCV: 1 = manual exposure, 3 = aperture priority (auto)
            cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, 1)
            cap.set(cv2.CAP_PROP_EXPOSURE, cam.exposure)
        if cam.white_balance_k is not None:
            cap.set(cv2.CAP_PROP_AUTO_WB, 0)
            cap.set(cv2.CAP_PROP_WB_TEMPERATURE, cam.white_balance_k)
        got = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
        if got != (cam.width, cam.height):
            cap.release()
            raise SourceError(f"{cam.device} gives {got[0]}x{got[1]}, not the configured {cam.width}x{cam.height}"
                              " (is it the HBVCAM, and set to MJPG?)")
        self._cap = cap

    def read(self) -> NDArray[np.uint8] | None:
        assert self._cap is not None
        ok, frame = self._cap.read()
        return frame if ok else None

    def skip(self) -> bool:
        assert self._cap is not None
        return bool(self._cap.grab())

    def set_station(self, station_id: str) -> None:  # the robot moves the camera; nothing to do here
        pass

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


class ReplaySource:
    """A recorded video file (MJPG AVI or anything OpenCV reads) or a folder of side-by-side frames, in
    order. Frames are produced on demand, so a recording of ``settle + frames`` per station in plan order
    replays a patrol exactly."""

    on_demand = True

    def __init__(self, path: Path, loop: bool) -> None:
        self.path, self.loop = path, loop
        self.description = f"replay {path}{' (looping)' if loop else ''}"
        self._cap: cv2.VideoCapture | None = None
        self._files: list[Path] = []
        self._index = 0
        self._count = 0

    def open(self) -> None:
        if self.path.is_dir():
            self._files = sorted(p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            if not self._files:
                raise SourceError(f"replay folder {self.path} holds no JPEG or PNG frames")
            self._count = len(self._files)
        else:
            cap = cv2.VideoCapture(str(self.path))
            if not cap.isOpened():
                raise SourceError(f"cannot read recording {self.path} (not a video OpenCV can decode?)")
            self._cap = cap
            self._count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        self._index = 0

    def _rewind_or_end(self) -> None:
        if not self.loop:
            raise EndOfRecording(f"end of {self.path} after {self._index} frames")
        self._index = 0
        if self._cap is not None:
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)

    def read(self) -> NDArray[np.uint8] | None:
        if self._index >= self._count:
            self._rewind_or_end()
        self._index += 1
        if self._cap is None:
            frame = cv2.imread(str(self._files[self._index - 1]), cv2.IMREAD_COLOR)
            return frame if frame is not None else None
        ok, frame = self._cap.read()
        if ok:
            return frame
        if self._count <= 0 or self._index >= self._count:  # the container's end (or no frame count at all)
            if self._index <= 1:
                raise SourceError(f"recording {self.path} gives no frames")
            self._index = self._count = max(self._count, self._index - 1)
            self._rewind_or_end()
            return self.read()
        return None  # a frame inside the file that does not decode: corrupt

    def skip(self) -> bool:
        self.read()
        return True

    def set_station(self, station_id: str) -> None:
        pass

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


class SimulatedSource:
    """The simulated shop (``worker.simulated``) rendered at the station the worker is at. Rendering a
    station takes a few seconds; its frames then differ only by sensor noise and MJPEG, like a camera's."""

    on_demand = True

    def __init__(self, plan: PatrolPlan) -> None:
        from app.layout import load_layout
        from app.simulation.synth import hbvcam_truth
        from worker.simulated import shop_spindles

        sim = plan.camera.simulated
        assert sim is not None  # checked by the plan model
        self.plan, self.sim = plan, sim
        self.description = f"simulated shop (seed {sim.seed}, {len(plan.stations)} stations)"
        self._cal = hbvcam_truth()
        self._spindles = shop_spindles(load_layout(plan.path(sim.layout)), sim.seed, sim.package_hours,
                                       sim.swap_minutes)
        self._station: str | None = None
        self._base: NDArray[np.uint8] | None = None
        self._rng = np.random.default_rng()

    def open(self) -> None:
        unknown = [s for s in self.plan.spindle_ids() if s not in self._spindles]
        if unknown:
            raise SourceError(f"simulated shop: spindle(s) {', '.join(unknown[:5])} are not in its layout")

    def set_station(self, station_id: str) -> None:
        if station_id != self._station:
            self._station, self._base = station_id, None

    def read(self) -> NDArray[np.uint8] | None:
        from worker.simulated import camera_frame, render_base, station_scene

        if self._station is None:
            self._station = self.plan.stations[0].id
        if self._base is None:
            station = self.plan.station(self._station)
            if station is None:
                raise SourceError(f"simulated shop: unknown station {self._station}")
            spindles = [self._spindles[v.spindle] for v in station.spindles]
            scene = station_scene(spindles, time.time(), self.sim.distance_mm, self.sim.slot_pitch_mm,
                                  seed=zlib.crc32(self._station.encode()) % 10_000)
            self._base = render_base(self._cal, scene)
        return camera_frame(self._base, self._rng)

    def skip(self) -> bool:
        return True

    def close(self) -> None:
        self._base = None


def make_source(plan: PatrolPlan) -> FrameSource:
    cam = plan.camera
    if cam.source == "v4l2":
        return V4L2Source(cam)
    if cam.source == "replay":
        assert cam.replay_path is not None
        return ReplaySource(plan.path(cam.replay_path), cam.replay_loop)
    return SimulatedSource(plan)
