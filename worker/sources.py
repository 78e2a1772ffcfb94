"""Frame sources: the HBVCAM over V4L2, a replayed recording, and the simulated shop.

Each runs inside the capture process (``worker.capture``). ``read()`` returns one side-by-side frame
(BGR, both eyes) or ``None`` for a frame that failed to decode; ``skip()`` advances without decoding
(used to let exposure settle and, for a live camera, to keep its buffer fresh between stations);
``EndOfRecording`` ends a replay that does not loop; ``SourceError`` means the device is gone.
"""

from __future__ import annotations

import json
import time
import zlib
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np
from numpy.typing import NDArray

from app.core.vision.imageio import IMAGE_SUFFIXES
from worker.plan import Camera, PatrolPlan, replay_manifest_path


class SourceError(Exception):
    """The camera or recording cannot be opened or read; the capture process restarts it later."""


class EndOfRecording(Exception):
    """A replay without loop has no more frames."""


class FrameSource(Protocol):
    description: str
    on_demand: bool  # True: frames are produced when asked (replay, simulated); False: a live stream
    # The station the last frame read was taken at: the one the robot reported (live camera), the one
    # rendered (simulated), the manifest's (replay); None where it cannot be established.
    frame_station: str | None

    @property
    def position(self) -> int: ...  # index of the next frame (a replay's; 0 for a live stream or simulation)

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
        self.frame_station: str | None = None  # the station the robot reported it is at
        self.position = 0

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

    def set_station(self, station_id: str) -> None:  # the robot moves the camera; its frames are now this station's
        self.frame_station = station_id

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


class ReplaySource:
    """A recorded video file (MJPG AVI or anything OpenCV reads) or a folder of side-by-side frames, in
    order, with a manifest naming the station of every frame (issue 13).

    Frames are produced on demand. On a station change the replay seeks to that station's next frames
    (the next lap's, wrapping when it loops), so a skipped, corrupt or repeated frame, or a restart of the
    capture, never hands one station's frame to another; ``frame_station`` says whose frame ``read()``
    returned. ``start_at`` resumes a restarted capture where the last one stopped.
    """

    on_demand = True

    def __init__(self, path: Path, loop: bool, manifest: Path, start_at: int = 0) -> None:
        self.path, self.loop, self.manifest = path, loop, manifest
        self.description = f"replay {path}{' (looping)' if loop else ''}, stations from {manifest.name}"
        self._cap: cv2.VideoCapture | None = None
        self._files: list[Path] = []
        self._stations: list[str | None] = []
        self._index = start_at
        self._count = 0
        self.frame_station: str | None = None

    @property
    def position(self) -> int:
        """Index of the next frame to be read."""
        return self._index

    def open(self) -> None:
        if not self.path.exists():
            raise SourceError(f"replay recording {self.path} does not exist (moved or deleted?)")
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
            if self._count <= 0:  # a stream without a frame count cannot be matched to its manifest
                raise SourceError(f"recording {self.path} gives no frame count (not a file of frames?)")
        self._stations = read_manifest(self.manifest, self._count)
        self._index = self._index % self._count if self._count else 0
        self._seek(self._index)

    def _seek(self, index: int) -> None:
        self._index = index
        if self._cap is not None:
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, index)

    def _rewind_or_end(self) -> None:
        if not self.loop:
            raise EndOfRecording(f"end of {self.path} after {self._index} frames")
        self._seek(0)

    def read(self) -> NDArray[np.uint8] | None:
        if self._index >= self._count:
            self._rewind_or_end()
        index = self._index
        self._index += 1
        self.frame_station = self._stations[index]
        if self._cap is None:
            frame = cv2.imread(str(self._files[index]), cv2.IMREAD_COLOR)
            return frame if frame is not None else None
        ok, frame = self._cap.read()
        return frame if ok else None  # a frame inside the file that does not decode: corrupt

    def skip(self) -> bool:
        self.read()
        return True

    def set_station(self, station_id: str) -> None:
        """Seek to the next frame recorded at ``station_id`` (from the current one on, then from the start
        when looping); a recording without that station is an error, the end of one that does not loop
        ends the replay."""
        if self._index < self._count and self._stations[self._index] == station_id:
            return
        ahead = [i for i in range(self._index, self._count) if self._stations[i] == station_id]
        if ahead:
            self._seek(ahead[0])
            return
        if station_id not in self._stations:
            raise SourceError(f"replay manifest {self.manifest} has no frame of station {station_id}")
        if not self.loop:
            raise EndOfRecording(f"end of {self.path}: no more frames of station {station_id}")
        self._seek(self._stations.index(station_id))

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


def read_manifest(path: Path, count: int) -> list[str | None]:
    """The station of each of a recording's ``count`` frames, from JSON ``{"frames": [station | null, ...]}``
    (null: a frame between stations). Raises SourceError naming the file and what is wrong with it."""
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise SourceError(f"replay manifest {path}: cannot read it ({exc.strerror or exc})") from None
    except json.JSONDecodeError as exc:
        raise SourceError(f"replay manifest {path}: not JSON (line {exc.lineno}: {exc.msg})") from None
    frames = doc.get("frames") if isinstance(doc, dict) else None
    if not isinstance(frames, list) or not all(f is None or (isinstance(f, str) and f) for f in frames):
        raise SourceError(f'replay manifest {path}: expected {{"frames": [station id or null, ...]}}')
    if len(frames) != count:
        raise SourceError(f"replay manifest {path} names {len(frames)} frames; the recording has {count}")
    return list(frames)


class SimulatedSource:
    """The simulated shop (``app.simulation.shop``) rendered at the station the worker is at. Rendering a
    station takes a few seconds; its frames then differ only by sensor noise and MJPEG, like a camera's."""

    on_demand = True

    def __init__(self, plan: PatrolPlan) -> None:
        from app.layout import load_layout
        from app.simulation.shop import shop_spindles
        from app.simulation.synth import hbvcam_truth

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
        self.frame_station: str | None = None
        self.position = 0

    def open(self) -> None:
        unknown = [s for s in self.plan.spindle_ids() if s not in self._spindles]
        if unknown:
            raise SourceError(f"simulated shop: spindle(s) {', '.join(unknown[:5])} are not in its layout")

    def set_station(self, station_id: str) -> None:
        if station_id != self._station:
            self._station, self._base = station_id, None

    def read(self) -> NDArray[np.uint8] | None:
        from app.simulation.shop import camera_frame, render_base, station_scene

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
        self.frame_station = self._station
        return camera_frame(self._base, self._rng)

    def skip(self) -> bool:
        return True

    def close(self) -> None:
        self._base = None


def make_source(plan: PatrolPlan, start_at: int = 0) -> FrameSource:
    """The plan's camera; ``start_at``: a replay's frame to resume at."""
    cam = plan.camera
    if cam.source == "v4l2":
        return V4L2Source(cam)
    if cam.source == "replay":
        assert cam.replay_path is not None
        return ReplaySource(plan.path(cam.replay_path), cam.replay_loop, replay_manifest_path(plan), start_at)
    return SimulatedSource(plan)
