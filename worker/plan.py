"""The patrol plan: the camera, how stations are triggered, and per station the spindles in view.

A YAML file validated by pydantic; unknown keys are errors and every error names its line
(``patrol.yaml line 31: stations[2].spindles[0].roi: ...``). Paths in the file are relative to the file.
See ``app/examples/patrol.yaml`` and ``docs/worker.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from app.core.vision.camera import StereoCalibration, load_calibration
from app.core.vision.errors import VisionError
from app.core.vision.localise import Roi
from app.yamlfile import parse_yaml_model, read_text
from worker.watchdog import Policy

# The calibration of the simulated camera is the renderer's own (app.simulation.synth.hbvcam_truth).
SIMULATED_CALIBRATION = "simulated"


class PlanError(Exception):
    """The patrol plan is unreadable or invalid; the message names the file and line."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SimulatedShop(_Strict):
    """The simulated camera's shop: bobbins from the layout, depleting at random per-spindle speeds."""

    layout: str = Field(description="shop layout YAML whose bobbin types give the simulated packages")
    seed: int = 1
    package_hours: tuple[float, float] = Field(default=(2.0, 8.0), description="full-to-empty time range, hours")
    swap_minutes: float = Field(default=10.0, ge=0, description="an empty bobbin is replaced after this long")
    distance_mm: float = Field(default=620.0, ge=300, le=1200, description="camera to bobbin axis")
    slot_pitch_mm: float = Field(default=200.0, gt=0, description="vertical distance of stacked bobbins in view")

    @model_validator(mode="after")
    def _hours(self) -> SimulatedShop:
        lo, hi = self.package_hours
        if not 0 < lo <= hi:
            raise ValueError("package_hours must be [min, max] with 0 < min <= max")
        return self


class Camera(_Strict):
    id: str = Field(default="hbvcam-1", min_length=1, max_length=64)
    source: Literal["v4l2", "replay", "simulated"] = "v4l2"
    device: str = Field(default="/dev/video0", description="prefer /dev/v4l/by-id/... (stable across re-plugging)")
    width: int = Field(default=3840, ge=64, le=16384, description="side-by-side frame width, both eyes")
    height: int = Field(default=1080, ge=48, le=8192)
    fps: float = Field(default=30.0, gt=0, le=240)
    exposure: float | None = Field(default=None, description="CAP_PROP_EXPOSURE in driver units; null = auto")
    white_balance_k: int | None = Field(default=None, ge=1000, le=15000, description="null = auto white balance")
    swap_halves: bool = Field(default=False, description="the right eye is the left half of the frame")
    settle_frames: int = Field(default=5, ge=0, le=300, description="frames dropped after opening / a station change")
    replay_path: str | None = Field(default=None, description="video file or folder of frames (source: replay)")
    replay_loop: bool = Field(default=True, description="start the recording again at its end")
    replay_manifest: str | None = Field(
        default=None, description="JSON naming the station of every recorded frame (source: replay); default "
                                  "<replay_path>.stations.json, or stations.json inside a folder of frames")
    simulated: SimulatedShop | None = None
    frame_timeout_s: float | None = Field(
        default=None, gt=0, le=3600,
        description="no frame for this long: kill and restart the capture (default 10 s; simulated 180 s)")
    startup_grace_s: float | None = Field(
        default=None, gt=0, le=3600,
        description="a camera just opened may take this long for its first frame (default 10 s; simulated 180 s)")

    def watchdog_policy(self) -> Policy:
        """The capture watchdog's timeouts for this camera. The simulated camera renders each station
        before its first frame, which takes from a few seconds to a minute on two busy cores; a hung
        driver is what the short defaults are for."""
        slow = self.source == "simulated"
        return Policy(frame_timeout_s=self.frame_timeout_s or (180.0 if slow else 10.0),
                      startup_grace_s=self.startup_grace_s or (180.0 if slow else 10.0))

    @model_validator(mode="after")
    def _source_needs(self) -> Camera:
        if self.source == "replay" and not self.replay_path:
            raise ValueError("source replay needs replay_path (a video file or a folder of frames)")
        if self.source == "simulated" and self.simulated is None:
            raise ValueError("source simulated needs a simulated: section (at least its layout)")
        if self.width % 2:
            raise ValueError("width must be even: the frame holds two eyes side by side")
        return self


class Trigger(_Strict):
    mode: Literal["timer", "http"] = "timer"
    interval_s: float = Field(default=10.0, ge=0, le=3600, description="timer: one station every this many s")
    control_host: str = "127.0.0.1"
    control_port: int = Field(default=8710, ge=0, le=65535, description="http: the worker's control port")


class Fusion(_Strict):
    frames: int = Field(default=5, ge=1, le=50, description="frames measured per station")
    min_frames: int = Field(default=2, ge=1, le=50, description="fewer good frames: the spindle is not reported")
    max_spread_mm: float = Field(default=0.5, gt=0, description="frames further apart than this: frames_disagree")

    @model_validator(mode="after")
    def _counts(self) -> Fusion:
        if self.min_frames > self.frames:
            raise ValueError("min_frames cannot exceed frames")
        return self


class SpindleView(_Strict):
    spindle: str = Field(min_length=1, max_length=64)
    roi: tuple[int, int, int, int] = Field(description="x, y, width, height in the raw left image")

    @model_validator(mode="after")
    def _box(self) -> SpindleView:
        x, y, w, h = self.roi
        if x < 0 or y < 0 or w <= 0 or h <= 0:
            raise ValueError("roi must be [x, y, width, height] with x, y >= 0 and a positive size")
        return self


class Station(_Strict):
    id: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")
    calibration: str | None = Field(default=None, description="overrides the plan's calibration")
    spindles: list[SpindleView] = Field(min_length=1, max_length=8)


class PatrolFile(_Strict):
    camera: Camera = Camera()
    calibration: str | None = Field(default=None, description="calibration YAML for every station")
    trigger: Trigger = Trigger()
    fusion: Fusion = Fusion()
    stations: list[Station] = Field(min_length=1)

    @model_validator(mode="after")
    def _consistent(self) -> PatrolFile:
        seen: set[str] = set()
        eye_w, eye_h = self.camera.width // 2, self.camera.height
        for si, st in enumerate(self.stations):
            if st.id in seen:
                raise ValueError(f"stations[{si}]: station id {st.id!r} appears twice")
            seen.add(st.id)
            if (st.calibration or self.calibration) is None:
                raise ValueError(f"stations[{si}] ({st.id}): no calibration (give one for the plan or the station)")
            names = [v.spindle for v in st.spindles]
            if len(set(names)) != len(names):
                raise ValueError(f"stations[{si}] ({st.id}): a spindle is listed twice")
            for vi, view in enumerate(st.spindles):
                x, y, w, h = view.roi
                if x + w > eye_w or y + h > eye_h:
                    raise ValueError(f"stations[{si}].spindles[{vi}].roi {list(view.roi)} lies outside the "
                                     f"{eye_w}x{eye_h} left image")
        return self


@dataclass(frozen=True)
class PatrolPlan:
    """A validated plan with its paths resolved against the plan file's folder."""

    file: PatrolFile
    base: Path
    name: str

    @property
    def camera(self) -> Camera:
        return self.file.camera

    @property
    def stations(self) -> list[Station]:
        return self.file.stations

    def station(self, station_id: str) -> Station | None:
        return next((s for s in self.file.stations if s.id == station_id), None)

    def path(self, relative: str) -> Path:
        p = Path(relative)
        return p if p.is_absolute() else self.base / p

    def spindle_ids(self) -> list[str]:
        return [v.spindle for st in self.file.stations for v in st.spindles]

    def rois(self, station: Station) -> list[Roi]:
        return [Roi(*v.roi) for v in station.spindles]

    def calibrations(self) -> dict[str, StereoCalibration]:
        """Each station's calibration, each file read once; a missing or bad file names the station."""
        from app.simulation.synth import hbvcam_truth

        cache: dict[str, StereoCalibration] = {}
        out: dict[str, StereoCalibration] = {}
        for st in self.file.stations:
            ref = st.calibration or self.file.calibration
            assert ref is not None  # checked by the model
            if ref not in cache:
                if ref == SIMULATED_CALIBRATION:
                    cache[ref] = hbvcam_truth()
                else:
                    try:
                        cache[ref] = load_calibration(self.path(ref))
                    except (VisionError, OSError) as exc:
                        raise PlanError(f"{self.name}: station {st.id}: calibration {self.path(ref)}: {exc}") from None
            out[st.id] = cache[ref]
        return out


def replay_manifest_path(plan: PatrolPlan) -> Path:
    """Where the replay's station manifest is: ``camera.replay_manifest``, else beside the recording."""
    cam = plan.camera
    assert cam.replay_path is not None
    if cam.replay_manifest:
        return plan.path(cam.replay_manifest)
    recording = plan.path(cam.replay_path)
    return recording / "stations.json" if recording.is_dir() else recording.with_name(recording.name + ".stations.json")


def parse_plan(text: str, name: str = "patrol plan", base: Path | None = None) -> PatrolPlan:
    model = parse_yaml_model(text, PatrolFile, name, PlanError, "with camera, trigger and stations")
    return PatrolPlan(file=model, base=base or Path("."), name=name)


def load_plan(path: str | Path) -> PatrolPlan:
    path = Path(path)
    plan = parse_plan(read_text(path, PlanError, "patrol plan"), name=str(path), base=path.resolve().parent)
    cam = plan.camera
    if cam.source == "replay" and cam.replay_path:
        if not plan.path(cam.replay_path).exists():
            raise PlanError(f"{path}: camera.replay_path: not found: {plan.path(cam.replay_path)}")
        manifest = replay_manifest_path(plan)
        if not manifest.is_file():
            # Issue 13: frames handed out by position put another spindle's reading under a spindle as soon
            # as one frame is skipped or the capture restarts; without the station of every frame a replay
            # cannot say which spindle it shows.
            raise PlanError(f"{path}: camera.replay_manifest: not found: {manifest} (a replay needs the station "
                            "of every frame: JSON {\"frames\": [\"<station id or null>\", ...]}, one per frame)")
    if cam.simulated is not None and not plan.path(cam.simulated.layout).is_file():
        raise PlanError(f"{path}: camera.simulated.layout: not found: {plan.path(cam.simulated.layout)}")
    return plan
