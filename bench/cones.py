"""Package shape benchmark (issue 6): cones measured as cones, cylinders as cylinders, damaged packages
never with a plain radius.

    .venv/bin/python -m bench.cones [--count 36] [--boards 12] [--seed 7]

Rendered scenes with known truth, measured in patrol mode (one ROI per spindle) with a calibration
estimated from rendered chessboards (as bench.table1 does, so calibration error is included):

- cones: half-angle 3, 6 or 9 deg, mid-height radius 40-90 mm, axis pitch and roll up to 3 deg,
  distance 540-671 mm (the paper's working range), light clutter and a stacked neighbour half the time;
- cylinders in the same conditions (the control: must stay cylinders);
- damaged: one package whose lower half is 1-20 mm thinner (sloughed layers, two merged packages), or a
  forearm-sized bar held across a silhouette.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import math
import platform
import statistics
import time
from dataclasses import dataclass

import numpy as np

from app.core.vision.camera import StereoCalibration
from app.core.vision.errors import VisionError
from app.core.vision.localise import Roi
from app.core.vision.measure import BobbinMeasurement, measure_rois
from app.core.vision.shape import yarn_volume_mm3
from app.simulation.synth import Bobbin, Imaging, Scene, bobbin_roi, hbvcam_truth, render_stereo, rotation_xyz
from bench.table1 import estimated_calibration


@dataclass
class Case:
    kind: str  # cone | cylinder | damaged
    half_angle_deg: float
    radius_mm: float
    distance_mm: float
    tilt_deg: tuple[float, float]
    shape: str | None = None  # measured; None = error
    radius_err_mm: float | None = None
    angle_err_deg: float | None = None
    volume_err_rel: float | None = None
    note: str = ""


def _package(rng: np.random.Generator, half_angle: float) -> tuple[Bobbin, float, tuple[float, float]]:
    tilt = (float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)))
    axis = rotation_xyz(tilt[0], 0.0, tilt[1]) @ np.array([0.0, 1.0, 0.0])
    distance = float(rng.uniform(540, 671))
    radius = float(rng.uniform(40, 90)) if half_angle < 8 else float(rng.uniform(40, 75))
    b = Bobbin((float(rng.uniform(-40, 60)), float(rng.uniform(-20, 20)), distance), radius, 150.0,
               float(rng.uniform(17, 22)), 190.0, axis=(axis[0], axis[1], axis[2]), cone_half_angle_deg=half_angle)
    return b, distance, tilt


def _neighbour(b: Bobbin, rng: np.random.Generator) -> Bobbin:
    """A bobbin stacked above or below, as on a creel (pitch 210 mm)."""
    side = 1.0 if rng.random() < 0.5 else -1.0
    x, y, z = b.centre_mm
    return Bobbin((x, y + side * 210.0, z), float(rng.uniform(35, 90)), 150.0, b.core_radius_mm, 190.0, axis=b.axis)


def _measure(cal_true: StereoCalibration, cal_est: StereoCalibration, bobbins: list[Bobbin], box: Bobbin,
             roi_radius: float, seed: int, clutter: float) -> BobbinMeasurement | VisionError:
    render = render_stereo(cal_true, Scene(bobbins=bobbins, clutter=clutter, seed=seed),
                           Imaging(supersample=2, jpeg_quality=90))
    roi = Roi(*bobbin_roi(box, cal_true, radius_mm=roi_radius))
    return measure_rois(render.left, render.right, cal_est, [roi])[0]


def run(count: int, boards: int, seed: int) -> dict[str, object]:
    cal_true = hbvcam_truth()
    cal_est, rms = estimated_calibration(cal_true, boards, seed)
    rng = np.random.default_rng(seed)
    cases: list[Case] = []
    for i in range(count):
        kind = ("cone", "cone", "cylinder", "damaged")[i % 4]
        half_angle = float((3.0, 6.0, 9.0)[(i // 4) % 3]) if kind == "cone" else 0.0
        b, distance, tilt = _package(rng, half_angle)
        clutter = float(rng.uniform(0.0, 0.6))
        bobbins = [b]
        note = ""
        if kind == "damaged":
            x, y, z = b.centre_mm
            if i % 8 == 3:
                step = float(rng.choice([1.0, 2.0, 4.0, 8.0, 20.0]))
                bobbins = [Bobbin((x, y - 37.5, z), b.package_radius_mm, 75.0, b.core_radius_mm, 115.0, axis=b.axis),
                           Bobbin((x, y + 37.5, z), b.package_radius_mm - step, 75.0, b.core_radius_mm, 115.0,
                                  axis=b.axis)]
                note = f"lower half {step:g} mm thinner"
            else:
                side = 1.0 if rng.random() < 0.5 else -1.0
                dx = side * (b.package_radius_mm + float(rng.uniform(-15, 10)))
                bobbins = [b, Bobbin((x + dx, y + float(rng.uniform(-40, 40)), z - 80.0), 12.0, 80.0, 11.0, 80.0,
                                     axis=(1.0, 0.0, 0.0), yarn_rgb=(0.8, 0.6, 0.5))]
                note = "bar across a silhouette"
        elif rng.random() < 0.5:
            bobbins.append(_neighbour(b, rng))
        large_end = b.package_radius_mm + 75.0 * math.tan(math.radians(half_angle))
        m = _measure(cal_true, cal_est, bobbins, b, large_end + 5.0, seed + i, clutter)
        case = Case(kind, half_angle, b.package_radius_mm, distance, tilt, note=note)
        if isinstance(m, BobbinMeasurement):
            case.shape = m.shape
            case.radius_err_mm = m.radius_mm - b.package_radius_mm
            if m.half_angle_deg is not None:
                case.angle_err_deg = m.half_angle_deg - half_angle
            if m.yarn_volume_cm3 is not None and kind != "damaged":
                t = math.tan(math.radians(half_angle))
                truth = yarn_volume_mm3(b.package_radius_mm - 75 * t, b.package_radius_mm + 75 * t, 150.0,
                                        b.core_radius_mm) / 1000
                case.volume_err_rel = m.yarn_volume_cm3 / truth - 1
        else:
            case.note = (note + "; " if note else "") + f"error: {m}"
        cases.append(case)
        d_r = "-" if case.radius_err_mm is None else f"{case.radius_err_mm:+.3f}"
        d_a = "-" if case.angle_err_deg is None else f"{case.angle_err_deg:+.3f}"
        print(f"{i:3d} {kind:8s} {half_angle:3.0f} deg R={b.package_radius_mm:5.1f} d={distance:5.1f} -> "
              f"{case.shape or 'ERROR'} dR={d_r} da={d_a} {case.note}", flush=True)
    return summarise(cases, rms)


def summarise(cases: list[Case], rms: float) -> dict[str, object]:
    def stats(values: list[float]) -> dict[str, float | int | None]:
        a = [abs(v) for v in values]
        return {"n": len(a), "mae": round(statistics.fmean(a), 4) if a else None,
                "max": round(max(a), 4) if a else None}

    out: dict[str, object] = {"date": time.strftime("%Y-%m-%d"), "machine": platform.machine(),
                              "calibration_rms_px": round(rms, 4)}
    for kind in ("cone", "cylinder", "damaged"):
        group = [c for c in cases if c.kind == kind]
        shapes = {s: sum(1 for c in group if c.shape == s) for s in ("cylinder", "cone", "unknown")}
        shapes["error"] = sum(1 for c in group if c.shape is None)
        out[kind] = {"n": len(group), "shapes": shapes}
    for angle in (3.0, 6.0, 9.0):
        group = [c for c in cases if c.kind == "cone" and c.half_angle_deg == angle and c.shape == "cone"]
        out[f"cone_{angle:g}deg"] = {"radius": stats([c.radius_err_mm for c in group if c.radius_err_mm is not None]),
                                     "half_angle": stats([c.angle_err_deg for c in group
                                                          if c.angle_err_deg is not None]),
                                     "volume_rel": stats([c.volume_err_rel for c in group
                                                          if c.volume_err_rel is not None])}
    cones = [c for c in cases if c.kind == "cone" and c.shape == "cone"]
    out["cones_all"] = {"radius": stats([c.radius_err_mm for c in cones if c.radius_err_mm is not None]),
                        "half_angle": stats([c.angle_err_deg for c in cones if c.angle_err_deg is not None])}
    cyl = [c for c in cases if c.kind == "cylinder" and c.shape == "cylinder"]
    out["cylinders_radius"] = stats([c.radius_err_mm for c in cyl if c.radius_err_mm is not None])
    out["cases"] = [c.__dict__ for c in cases]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=36)
    parser.add_argument("--boards", type=int, default=12)
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()
    summary = run(args.count, args.boards, args.seed)
    os.makedirs("bench/out", exist_ok=True)
    with open("bench/out/cones.json", "w") as f:
        json.dump(summary, f, indent=1, default=float)
    print(json.dumps({k: v for k, v in summary.items() if k != "cases"}, indent=1))


if __name__ == "__main__":
    main()
