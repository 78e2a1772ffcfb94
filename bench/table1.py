"""Reproduce the shape of the paper's Table 1 on a seeded rendered set.

    .venv/bin/python -m bench.table1 [--count 40] [--seed 2026] [--out bench/out/table1.json]

Per bobbin: true radius, and measured value and error for geometric, lsq, monocular and sgbm; MAE per
scene type inside and outside the recommended range (540-671 mm); failures; the measurement time of each
method per frame, measured in the same run on one core (OpenCV and BLAS limited to one thread). The
calibration is estimated from rendered chessboards, not the true one.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from app.core.vision.calibrate import calibrate_stereo
from app.core.vision.camera import StereoCalibration
from app.core.vision.errors import VisionError
from app.core.vision.localise import Roi
from app.core.vision.measure import METHODS, MeasureOptions, MeasureResult, measure_stereo
from app.simulation.synth import (
    Bobbin,
    bench_scene,
    bobbin_roi,
    chessboard_poses,
    hbvcam_truth,
    render_chessboard_pair,
    render_stereo,
)

RECOMMENDED = (540.0, 671.0)


def estimated_calibration(truth: StereoCalibration, pairs: int, seed: int) -> tuple[StereoCalibration, float]:
    views = []
    for i, (R, origin) in enumerate(chessboard_poses(pairs, seed=seed)):
        left, right = render_chessboard_pair(truth, R, origin, seed=seed + i)
        views.append((f"board{i:02d}", left, right))
    result = calibrate_stereo(views, (9, 6), 25.0)
    return result.calibration.rectified(), result.rms_px


def _match(result: MeasureResult, truth: Bobbin) -> float | None:
    best, best_d = None, 0.5 * truth.package_radius_mm
    for b in result.bobbins:
        d = float(np.linalg.norm(np.array(b.center_mm) - np.array(truth.centre_mm)))
        if d < best_d:
            best, best_d = b.radius_mm, d
    return best


@dataclass
class Row:
    index: int
    kind: str
    distance_mm: float
    true_mm: float
    measured: dict[str, float | None]
    times_ms: dict[str, float]
    roi_ms: float | None
    bobbins_in_frame: int
    uncertainty_mm: float | None
    core_error_mm: float | None


def run(count: int, seed: int, boards: int) -> dict[str, object]:
    cv2.setNumThreads(1)
    truth_cal = hbvcam_truth()
    t0 = time.perf_counter()
    calib, calib_rms = estimated_calibration(truth_cal, boards, seed)
    print(f"calibrated from {boards} rendered chessboard pairs: RMS {calib_rms:.3f} px "
          f"({time.perf_counter() - t0:.0f} s)", flush=True)
    rng = np.random.default_rng(seed)
    rows: list[Row] = []
    for i in range(count):
        kind = "lab" if i % 2 == 0 else "workshop"
        radius = float(rng.uniform(35, 115))
        # Half inside the recommended range, half over the whole 450-900 mm span.
        distance = float(rng.uniform(*RECOMMENDED)) if (i // 2) % 2 == 0 else float(rng.uniform(450, 900))
        scene, imaging = bench_scene(kind, radius, distance, seed=seed * 1000 + i)
        render = render_stereo(truth_cal, scene, imaging)
        main = scene.bobbins[0]
        measured: dict[str, float | None] = {}
        times: dict[str, float] = {}
        n_found, sigma, core_err = 0, None, None
        for method in METHODS:
            try:
                # Where the core tube is not measured, the spindle's configured core radius is used (here
                # the true one), as it would be in the plant; SGBM cannot work without one.
                opts = MeasureOptions(method=method, core_radius_mm=main.core_radius_mm)
                res = measure_stereo(render.left, render.right, calib, options=opts)
                measured[method] = _match(res, main)
                times[method] = res.elapsed_ms
                if method == "geometric":
                    n_found = len(res.bobbins)
                    hit = [b for b in res.bobbins if b.radius_mm == measured[method]]
                    sigma = hit[0].uncertainty_mm if hit else None
                    core_err = (hit[0].core_radius_mm - main.core_radius_mm
                                if hit and hit[0].core_source == "measured" and hit[0].core_radius_mm else None)
            except VisionError as exc:
                measured[method] = None
                times[method] = float("nan")
                print(f"  {method}: {exc}")
        roi_ms = None
        try:
            roi = Roi(*bobbin_roi(main, truth_cal))
            res = measure_stereo(render.left, render.right, calib, rois=[roi])
            roi_ms = res.elapsed_ms
        except VisionError as exc:
            print(f"  roi: {exc}")
        row = Row(i, kind, main.distance_mm(), radius, measured, times, roi_ms, n_found, sigma, core_err)
        rows.append(row)
        errs = " ".join(f"{m}={'FAIL' if v is None else f'{v - radius:+.3f}'}" for m, v in measured.items())
        core = "-" if core_err is None else f"{core_err:+.3f}"  # per frame: which core a change moved
        print(f"{i:3d} {kind:8s} d={row.distance_mm:6.1f} R={radius:7.3f}  {errs} core={core}", flush=True)
    return summarise(rows, calib_rms, boards)


def summarise(rows: list[Row], calib_rms: float, boards: int) -> dict[str, object]:
    def mae(method: str, pred: Callable[[Row], bool]) -> tuple[float | None, int, int]:
        sel = [r for r in rows if pred(r)]
        errs = [abs(v - r.true_mm) for r in sel if (v := r.measured[method]) is not None]
        fails = sum(r.measured[method] is None for r in sel)
        return (float(np.mean(errs)) if errs else None), len(sel), fails

    def inside(r: Row) -> bool:
        return RECOMMENDED[0] <= r.distance_mm <= RECOMMENDED[1]

    groups = {
        "lab, 540-671 mm": lambda r: r.kind == "lab" and inside(r),
        "lab, outside": lambda r: r.kind == "lab" and not inside(r),
        "workshop, 540-671 mm": lambda r: r.kind == "workshop" and inside(r),
        "workshop, outside": lambda r: r.kind == "workshop" and not inside(r),
        "all, 540-671 mm": inside,
        "all, 450-900 mm": lambda r: True,
    }
    table = {name: {m: mae(m, pred) for m in METHODS} for name, pred in groups.items()}
    times: dict[str, float] = {m: float(np.nanmedian([r.times_ms[m] for r in rows])) for m in METHODS}
    per_bobbin = [r.times_ms["geometric"] / max(r.bobbins_in_frame, 1) for r in rows]
    roi_times = [r.roi_ms for r in rows if r.roi_ms is not None]
    z = [abs(r.measured["geometric"] - r.true_mm) / r.uncertainty_mm for r in rows
         if r.measured["geometric"] is not None and r.uncertainty_mm]
    return {
        "date": time.strftime("%Y-%m-%d"),
        "machine": (f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
                    f"OpenCV {cv2.__version__}"),
        "calibration_rms_px": calib_rms, "boards": boards,
        "rows": [r.__dict__ for r in rows],
        "mae": {g: {m: {"mae_mm": v[0], "n": v[1], "failures": v[2]} for m, v in t.items()} for g, t in table.items()},
        "median_time_ms_per_frame": times,
        "median_geometric_ms_per_bobbin_full_frame": float(np.median(per_bobbin)),
        "median_geometric_ms_per_bobbin_with_roi": float(np.median(roi_times)) if roi_times else None,
        "sgbm_over_geometric_speed": times["sgbm"] / times["geometric"],
        "fraction_within_1_sigma": float(np.mean(np.array(z) <= 1.0)) if z else None,
        "fraction_within_3_sigma": float(np.mean(np.array(z) <= 3.0)) if z else None,
        "core_measured": sum(r.core_error_mm is not None for r in rows),
        "core_mae_mm": (float(np.mean([abs(r.core_error_mm) for r in rows if r.core_error_mm is not None]))
                        if any(r.core_error_mm is not None for r in rows) else None),
    }


def markdown(summary: dict) -> str:
    out = ["| group | " + " | ".join(METHODS) + " |", "|---|" + "---|" * len(METHODS)]
    for group, methods in summary["mae"].items():
        cells = []
        for m in METHODS:
            v = methods[m]
            value = "-" if v["mae_mm"] is None else f"{v['mae_mm']:.3f}"
            cells.append(f"{value} (n={v['n']}, fail {v['failures']})")
        out.append(f"| {group} | " + " | ".join(cells) + " |")
    out.append("")
    out.append("| # | scene | distance mm | true R mm | " + " | ".join(f"{m} err" for m in METHODS) + " |")
    out.append("|---|---|---|---|" + "---|" * len(METHODS))
    for r in summary["rows"]:
        errs = ["FAIL" if r["measured"][m] is None else f"{r['measured'][m] - r['true_mm']:+.3f}" for m in METHODS]
        head = f"| {r['index']} | {r['kind']} | {r['distance_mm']:.1f} | {r['true_mm']:.3f} | "
        out.append(head + " | ".join(errs) + " |")
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=40)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--boards", type=int, default=16)
    parser.add_argument("--out", type=Path, default=Path("bench/out/table1.json"))
    args = parser.parse_args()
    summary = run(args.count, args.seed, args.boards)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=1, default=float))
    print(markdown(summary))
    for key in ("median_time_ms_per_frame", "median_geometric_ms_per_bobbin_full_frame",
                "median_geometric_ms_per_bobbin_with_roi", "sgbm_over_geometric_speed", "fraction_within_1_sigma",
                "fraction_within_3_sigma", "calibration_rms_px", "core_measured", "core_mae_mm"):
        print(f"{key}: {summary[key]}")


if __name__ == "__main__":
    main()
