"""Measurement time after decoding, on one core: geometric (full frame and per ROI) against SGBM.

    .venv/bin/python -m bench.speed [--frames 6] [--repeat 5]

Frames are the demo creel (two stacked bobbins and a neighbour) and Table 1 workshop scenes, rendered once;
each method is timed ``--repeat`` times per frame and the median is reported. OpenCV runs on one thread.
Patrol mode boxes every bobbin of the scene (``bobbin_roi``): the boxes it measures are timed together,
per measured bobbin, and the boxes it cannot (a bobbin cut by the image border) apart, once.

With ``--foreign DIR`` (the foreign stereo sample, ../shared/data/foreign-stereo) the ROI mode is also timed on
frames the project did not render, in each target's tight box and in that box grown by 15 % (a patrol plan's):
there closed cells rarely form and the side-pair search does the work, as it will on a real camera's frames.
Each box is measured once; the median per measured box and per box that gives nothing are reported.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import contextlib
import json
import platform
import statistics
import time
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from app.core.vision.calibrate import StereoCalibration
from app.core.vision.camera import load_calibration
from app.core.vision.errors import VisionError
from app.core.vision.imageio import read_image
from app.core.vision.localise import Roi
from app.core.vision.measure import BobbinMeasurement, MeasureOptions, measure_rois, measure_stereo
from app.simulation.synth import Imaging, Scene, bench_scene, bobbin_roi, demo_scene, hbvcam_truth, render_stereo


def _timed(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1000)
    return statistics.median(times)


def _whole_frame(left: NDArray[np.uint8], right: NDArray[np.uint8], calib: StereoCalibration) -> None:
    """The whole-frame mode; a frame where it finds nothing still costs its time."""
    with contextlib.suppress(VisionError):
        measure_stereo(left, right, calib)


def _foreign(data: Path) -> dict[str, dict[str, float | int | None]]:
    """The ROI mode's time on the foreign sample: per box mode, the median ms of a box measured and of one not."""
    cases = json.loads((data / "cases.json").read_text())
    calib = load_calibration(data / "calib_true.yml")
    frames = [(read_image(data / c["left"]), read_image(data / c["right"]), Roi(*c["roi"])) for c in cases["cases"]]
    out: dict[str, dict[str, float | int | None]] = {}
    for mode, grow in (("tight", 0.0), ("grown 15 %", 0.15)):
        measured: list[float] = []
        unmeasured: list[float] = []
        for left, right, roi in frames:
            box = roi.grown(grow, left.shape[1], left.shape[0]) if grow else roi
            t0 = time.perf_counter()
            outcome = measure_rois(left, right, calib, [box])[0]
            ms = (time.perf_counter() - t0) * 1000
            (measured if isinstance(outcome, BobbinMeasurement) else unmeasured).append(ms)
        out[mode] = {"measured": len(measured), "boxes": len(frames),
                     "ms_per_measured_box": statistics.median(measured) if measured else None,
                     "ms_per_unmeasured_box": statistics.median(unmeasured) if unmeasured else None}
        print(f"foreign sample, {mode} boxes: {len(measured)}/{len(frames)} measured, "
              f"{out[mode]['ms_per_measured_box'] or float('nan'):.0f} ms per measured box (median), "
              f"{out[mode]['ms_per_unmeasured_box'] or float('nan'):.0f} ms per box that gives nothing", flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=6)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--foreign", type=Path, default=None, metavar="DIR",
                        help="also time the ROI mode on the foreign stereo sample in DIR")
    args = parser.parse_args()
    if args.foreign is not None and not (args.foreign / "cases.json").is_file():
        parser.error(f"--foreign {args.foreign}: no cases.json there (the foreign stereo sample's folder)")
    cv2.setNumThreads(1)
    calib = hbvcam_truth().rectified()
    scenes: list[tuple[Scene, Imaging | None]] = [(demo_scene(s), None) for s in (1, 2)]
    rng = np.random.default_rng(7)
    for i in range(max(args.frames - 2, 0)):
        scene, imaging = bench_scene("workshop", float(rng.uniform(40, 100)), float(rng.uniform(560, 660)), seed=90 + i)
        scenes.append((scene, imaging))
    renders = [(scene, render_stereo(calib, scene, imaging)) for scene, imaging in scenes]
    rows = []
    for k, (scene, r) in enumerate(renders):
        # The patrol plan's boxes: each bobbin's own box with a 40 px margin, from the scene's truth (not from
        # the full-frame result, whose false finds would put a box on bare wall).
        rois = [Roi(*bobbin_roi(b, calib)) for b in scene.bobbins]
        n = len(rois)
        outcomes = measure_rois(r.left, r.right, calib, rois)
        # A box whose bobbin cannot be measured (cut by the image border, hidden by a neighbour) costs its
        # whole side-pair budget: timed apart, so that the per-bobbin figure is the measured bobbins'.
        ok = [roi for roi, o in zip(rois, outcomes, strict=True) if isinstance(o, BobbinMeasurement)]
        failed = [roi for roi, o in zip(rois, outcomes, strict=True) if not isinstance(o, BobbinMeasurement)]
        t_full = _timed(lambda r=r: _whole_frame(r.left, r.right, calib), args.repeat)
        t_roi = _timed(lambda r=r, rois=ok: measure_rois(r.left, r.right, calib, rois), args.repeat) if ok else None
        t_fail = _timed(lambda r=r, rois=failed: measure_rois(r.left, r.right, calib, rois), 1) if failed else None
        t_sgbm = _timed(lambda r=r: measure_stereo(r.left, r.right, calib, options=MeasureOptions(
            method="sgbm", core_radius_mm=19.0)), max(1, args.repeat // 2))
        per_ok = None if t_roi is None else t_roi / len(ok)
        per_fail = None if t_fail is None else t_fail / len(failed)
        rows.append({"frame": k, "bobbins": n, "measured_in_roi": len(ok), "geometric_ms": t_full,
                     "geometric_ms_per_bobbin": t_full / max(n, 1), "roi_ms_per_measured_bobbin": per_ok,
                     "roi_ms_per_unmeasured_box": per_fail, "sgbm_ms": t_sgbm})
        print(f"frame {k}: {n} bobbins ({len(ok)} measured in their ROI)  geometric {t_full:6.1f} ms "
              f"({t_full / max(n, 1):5.1f}/bobbin)  roi {per_ok or float('nan'):5.1f} ms per measured bobbin, "
              f"{per_fail or float('nan'):6.1f} ms per unmeasured box  sgbm {t_sgbm:7.1f} ms", flush=True)
    med = {key: statistics.median(v for r in rows if (v := r[key]) is not None)
           for key in rows[0] if key not in ("frame", "bobbins")}
    summary = {"date": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()}, {os.cpu_count()} cores, "
               f"Python {platform.python_version()}, OpenCV {cv2.__version__}", "median": med,
               "sgbm_over_geometric": med["sgbm_ms"] / med["geometric_ms"], "rows": rows}
    if args.foreign is not None:
        summary["foreign"] = _foreign(args.foreign)
    print(json.dumps({k: v for k, v in summary.items() if k != "rows"}, indent=1))


if __name__ == "__main__":
    main()
