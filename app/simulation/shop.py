"""The simulated shop: bobbins that deplete at per-spindle speeds and are replaced when empty, rendered
by the vision core's ray caster as the patrol camera would see them at each station.

The state of every bobbin is a pure function of wall-clock time (seeded phases and speeds from a fixed
epoch), so a restarted capture process, or a second worker, sees the same shop. The geometry of a
station (bobbins stacked in slots ``slot_pitch_mm`` apart at ``distance_mm``) is shared with
``example_plan``, which writes the patrol plan's regions for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import yaml
from numpy.typing import NDArray

from app.core.vision.camera import StereoCalibration
from app.core.yarn import radius_left_mm
from app.layout import Layout
from app.simulation.synth import Bobbin, Imaging, Scene, bobbin_roi, render_stereo

EPOCH_S = 1_767_225_600.0  # 2026-01-01T00:00:00Z: phases count from here
CORE_STUB_MM = 20.0  # core tube showing above and below the package
_COLOURS = [(0.92, 0.90, 0.86), (0.78, 0.86, 0.95), (0.95, 0.85, 0.70), (0.85, 0.92, 0.80)]


@dataclass(frozen=True)
class SimulatedSpindle:
    """One spindle: a package emptied linearly in cross-section area (constant yarn speed), then
    ``swap_s`` with a bare core, then a full package again."""

    core_radius_mm: float
    full_radius_mm: float
    package_height_mm: float
    empty_after_s: float  # full to empty
    swap_s: float
    phase_s: float
    colour: tuple[float, float, float]

    def radius_at(self, t: float) -> float:
        """Package radius (mm) at unix time ``t``; a bare core (core + 0.5 mm) while waiting for the swap."""
        cycle = self.empty_after_s + self.swap_s
        into = (t - EPOCH_S + self.phase_s) % cycle
        if into >= self.empty_after_s:
            return self.core_radius_mm + 0.5
        full_area = self.full_radius_mm**2 - self.core_radius_mm**2
        return radius_left_mm(self.core_radius_mm, full_area, full_area * into / self.empty_after_s)


def shop_spindles(layout: Layout, seed: int = 1, package_hours: tuple[float, float] = (2.0, 8.0),
                  swap_minutes: float = 10.0) -> dict[str, SimulatedSpindle]:
    """Seeded speeds and phases for every spindle of the layout."""
    rng = np.random.default_rng(seed)
    out = {}
    for sid in sorted(layout.spindles):
        spec = layout.spindles[sid].spec
        empty_after = float(rng.uniform(*package_hours)) * 3600.0
        out[sid] = SimulatedSpindle(
            core_radius_mm=spec.core_radius_mm, full_radius_mm=spec.full_radius_mm,
            package_height_mm=spec.package_height_mm, empty_after_s=empty_after, swap_s=swap_minutes * 60.0,
            phase_s=float(rng.uniform(0, empty_after)), colour=_COLOURS[int(rng.integers(len(_COLOURS)))],
        )
    return out


def slot_bobbin(spindle: SimulatedSpindle, slot: int, slots: int, radius_mm: float, distance_mm: float,
                pitch_mm: float) -> Bobbin:
    """The bobbin in slot ``slot`` (0 = top) of ``slots`` stacked in view, its axis ``distance_mm`` away."""
    y = (slot - (slots - 1) / 2) * pitch_mm
    return Bobbin((15.0, y, distance_mm), radius_mm, spindle.package_height_mm, spindle.core_radius_mm,
                  spindle.package_height_mm + 2 * CORE_STUB_MM, yarn_rgb=spindle.colour)


def station_scene(spindles: list[SimulatedSpindle], t: float, distance_mm: float, pitch_mm: float,
                  seed: int) -> Scene:
    bobbins = [slot_bobbin(s, i, len(spindles), s.radius_at(t), distance_mm, pitch_mm)
               for i, s in enumerate(spindles)]
    return Scene(bobbins=bobbins, clutter=0.5, uneven_light=0.1, seed=seed)


def render_base(cal: StereoCalibration, scene: Scene) -> NDArray[np.uint8]:
    """The noiseless side-by-side render of a station; frames add sensor noise and MJPEG to it."""
    render = render_stereo(cal, scene, Imaging(supersample=2, noise_sigma=0.0, jpeg_quality=None))
    return render.side_by_side()


def camera_frame(base: NDArray[np.uint8], rng: np.random.Generator, noise_sigma: float = 2.0,
                 jpeg_quality: int = 90) -> NDArray[np.uint8]:
    """One frame as the camera streams it: fresh sensor noise, then MJPEG compression."""
    import cv2

    noisy = np.clip(base.astype(np.float32) + rng.normal(0.0, noise_sigma, base.shape), 0, 255).astype(np.uint8)
    ok, jpeg = cv2.imencode(".jpg", noisy, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
    if not ok:  # pragma: no cover - encoding a valid uint8 image does not fail
        raise RuntimeError("JPEG encoding failed")
    frame = cv2.imdecode(jpeg, cv2.IMREAD_COLOR)
    assert frame is not None  # the JPEG was made just above
    return np.asarray(frame, dtype=np.uint8)


def _walking_order(layout: Layout) -> list[str]:
    """Machines row by row, snaking: odd rows by increasing column, even rows back."""
    machines = sorted(layout.machines, key=lambda m: (m.row, m.column if m.row % 2 else -m.column))
    return [m.id for m in machines]


def example_plan(layout: Layout, cal: StereoCalibration, layout_ref: str, distance_mm: float = 620.0,
                 pitch_mm: float = 200.0, per_station: int = 2, interval_s: float = 5.0) -> str:
    """A patrol plan (YAML text) for the simulated camera: per machine, one station per ``per_station``
    creel positions (top first), each spindle's region the box of its bobbin at full radius."""
    stations = []
    by_machine: dict[str, list[str]] = {}
    for sid, sp in sorted(layout.spindles.items(), key=lambda kv: kv[1].position):
        by_machine.setdefault(sp.machine_id, []).append(sid)
    sims = shop_spindles(layout)
    for mid in _walking_order(layout):
        ids = by_machine.get(mid, [])
        for k in range(0, len(ids), per_station):
            group = ids[k:k + per_station]
            views = []
            for slot, sid in enumerate(group):
                sim = sims[sid]
                b = slot_bobbin(sim, slot, len(group), sim.full_radius_mm, distance_mm, pitch_mm)
                views.append({"spindle": sid, "roi": list(bobbin_roi(b, cal, margin_px=30))})
            stations.append({"id": f"{mid}-{chr(ord('A') + k // per_station)}", "spindles": views})
    doc = {
        "camera": {"id": "sim-1", "source": "simulated", "settle_frames": 0,
                   "simulated": {"layout": layout_ref, "seed": 1, "distance_mm": distance_mm,
                                 "slot_pitch_mm": pitch_mm}},
        "calibration": "simulated",
        "trigger": {"mode": "timer", "interval_s": interval_s},
        "fusion": {"frames": 3, "min_frames": 2, "max_spread_mm": 0.5},
        "stations": stations,
    }
    header = ("# Patrol plan for the example shop (examples/layout.yaml) seen by the simulated camera.\n"
              "# Written by `python -m app.simulation.shop`; schema and every key: docs/worker.md.\n")
    return header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=120)


def main() -> None:
    import argparse

    from app.layout import load_layout
    from app.simulation.synth import hbvcam_truth

    parser = argparse.ArgumentParser(description="write the example patrol plan for the simulated camera")
    parser.add_argument("--layout", default="app/examples/layout.yaml")
    parser.add_argument("--layout-ref", default="layout.yaml", help="the layout path as the plan names it")
    parser.add_argument("--out", default="app/examples/patrol.yaml")
    args = parser.parse_args()
    text = example_plan(load_layout(args.layout), hbvcam_truth(), args.layout_ref)
    with open(args.out, "w", encoding="utf-8") as f:
        f.write(text)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
