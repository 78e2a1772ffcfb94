"""The measurement on frames it was not made with: the foreign stereo sample (issue 10).

    .venv/bin/python -m bench.foreign [--data ../shared/data/foreign-stereo] [--grow 0.15 0.3 0.5]
                                      [--no-chessboard] [--out bench/out/foreign.json]

The sample comes from an independent ray-tracer (another rig, photographed textures, soft shadows,
vignetting, a sensor model, JPEG as a camera writes it; its README). Every frame is measured

- with the tight ROI of the target (``roi`` in cases.json), and with that box grown by each ``--grow``
  fraction on every side (a patrol plan's region, which also holds parts of neighbours);
- in the whole frame, where the target counts as found when a reported bobbin's axis point lies within
  half its radius of the true one;

once with the sample's true calibration and once with one estimated from its 14 chessboard pairs by
``calibrate_stereo`` (unless ``--no-chessboard``). Per frame: true and measured radius, error, sigma and
flags; then the summary the issue's targets are stated in. Distances compare depth (z) of the axis point,
as the sample's truth states it.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import platform
import statistics
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from app.core.vision.calibrate import calibrate_stereo
from app.core.vision.camera import StereoCalibration, load_calibration
from app.core.vision.errors import VisionError
from app.core.vision.imageio import read_image
from app.core.vision.localise import Roi
from app.core.vision.measure import BobbinMeasurement, measure_rois, measure_stereo
from app.core.vocabulary import UNSOUND  # a reading without these is "sound"

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "foreign-stereo"
IN_RANGE = (540.0, 680.0)  # the sample's in_working_range flag
# Flags that put the reading itself in doubt; a reading with none of them is trusted downstream.
DOUBT = frozenset({"shape_inconsistent", "left_right_disagree", "low_match_score"})


def grown(roi: list[int], fraction: float, size: tuple[int, int]) -> Roi:
    """The box grown by ``fraction`` of its width and height on every side, clipped to the image."""
    return Roi(*roi).grown(fraction, *size)


def reading(case: dict[str, Any], m: BobbinMeasurement | VisionError) -> dict[str, Any]:
    row: dict[str, Any] = {"id": case["id"], "true_mm": case["radius_mm"],
                           "in_range": bool(case["flags"]["in_working_range"])}
    if isinstance(m, VisionError):
        row["error"] = str(m)
        return row
    row.update(measured_mm=round(m.radius_mm, 4), err_mm=round(m.radius_mm - case["radius_mm"], 4),
               sigma_mm=round(m.uncertainty_mm, 4), flags=m.flags, shape=m.shape,
               core_true_mm=case["core_radius_mm"],
               core_mm=None if m.core_source != "measured" or m.core_radius_mm is None else round(m.core_radius_mm, 3),
               z_true_mm=round(case["axis_center_left_cam_mm"][2], 1), z_mm=round(m.center_mm[2], 1))
    return row


def is_of(m: BobbinMeasurement, bobbin: dict[str, Any]) -> bool:
    """Whether reading ``m`` is of the true ``bobbin`` (a case's target or one of its ``bobbins[]``): its axis
    point within half the bobbin's radius of the true one."""
    return bool(np.linalg.norm(np.array(m.center_mm) - np.array(bobbin["axis_center_left_cam_mm"]))
                < 0.5 * bobbin["radius_mm"])


def whole_frame(case: dict[str, Any], left: NDArray[np.uint8], right: NDArray[np.uint8], calib: StereoCalibration
                ) -> dict[str, Any]:
    try:
        result = measure_stereo(left, right, calib)
    except VisionError as exc:
        return reading(case, exc)
    near = [b for b in result.bobbins if is_of(b, case)]
    if not near:
        row = reading(case, VisionError(f"target not among the {len(result.bobbins)} bobbins reported"))
    else:
        row = reading(case, near[0])
    row["reported"] = len(result.bobbins)
    # A reported bobbin that is none of the frame's (its axis more than half a radius from every true one): the
    # whole frame has no spindle to hold a reading to, so such a reading is what a false find costs.
    row["false_reports"] = [{"radius_mm": round(b.radius_mm, 2), "flags": b.flags} for b in result.bobbins
                            if not any(is_of(b, t) for t in case["bobbins"])]
    return row


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    measured = [r for r in rows if "err_mm" in r]
    trusted = [r for r in measured if not DOUBT & set(r["flags"])]
    sound = [r for r in measured if not UNSOUND & set(r["flags"])]

    def mae(sel: list[dict[str, Any]]) -> float | None:
        return round(statistics.fmean(abs(r["err_mm"]) for r in sel), 4) if sel else None

    z = [abs(r["err_mm"]) / max(r["sigma_mm"], 1e-9) for r in measured]
    cores = [r for r in measured if r["core_mm"] is not None]
    return {
        "n": len(rows), "measured": len(measured), "trusted": len(trusted),
        "mae_mm": mae(measured), "mae_in_range_mm": mae([r for r in measured if r["in_range"]]),
        "trusted_mae_mm": mae(trusted), "trusted_mae_in_range_mm": mae([r for r in trusted if r["in_range"]]),
        "trusted_max_mm": round(max(abs(r["err_mm"]) for r in trusted), 4) if trusted else None,
        "within_1_sigma": round(sum(v <= 1.0 for v in z) / len(z), 3) if z else None,
        "within_3_sigma": round(sum(v <= 3.0 for v in z) / len(z), 3) if z else None,
        "median_z": round(statistics.median(z), 2) if z else None,  # 0.67 for errors that are normal in sigma
        "wrong_by_1mm_unflagged": sum(abs(r["err_mm"]) > 1.0 for r in trusted),
        "sound": len(sound), "sound_mae_mm": mae(sound),
        "sound_max_mm": round(max(abs(r["err_mm"]) for r in sound), 4) if sound else None,
        "sound_wrong_by_1mm": sum(abs(r["err_mm"]) > 1.0 for r in sound),
        "core_measured": len(cores),
        "false_reports": sum(len(r.get("false_reports", ())) for r in rows),
        "false_reports_sound": sum(not UNSOUND & set(f["flags"]) for r in rows for f in r.get("false_reports", ())),
        "core_mae_mm": round(statistics.fmean(abs(r["core_mm"] - r["core_true_mm"]) for r in cores), 4)
        if cores else None,
    }


def run(data: Path, grows: list[float], chessboard: bool) -> dict[str, Any]:
    cv2.setNumThreads(1)
    cases = json.loads((data / "cases.json").read_text())["cases"]
    calibs: dict[str, StereoCalibration] = {"true": load_calibration(data / "calib_true.yml")}
    machine = f"{platform.machine()}, {os.cpu_count()} cores"
    out: dict[str, Any] = {"date": time.strftime("%Y-%m-%d"), "machine": machine, "runs": {}}
    if chessboard:
        views = []
        for left_path in sorted((data / "chessboard").glob("left_*.jpg")):
            right_path = left_path.with_name(left_path.name.replace("left_", "right_"))
            views.append((left_path.stem, read_image(str(left_path)), read_image(str(right_path))))
        result = calibrate_stereo(views, (9, 6), 25.0)
        calibs["chessboard"] = result.calibration
        out["chessboard_rms_px"] = round(result.rms_px, 4)
    for cal_name, calib in calibs.items():
        modes: dict[str, list[dict[str, Any]]] = {"tight": []}
        for g in grows:
            modes[f"grow_{g:g}"] = []
        modes["whole_frame"] = []
        for case in cases:
            left, right = read_image(str(data / case["left"])), read_image(str(data / case["right"]))
            size = (left.shape[1], left.shape[0])
            boxes = {"tight": Roi(*case["roi"]), **{f"grow_{g:g}": grown(case["roi"], g, size) for g in grows}}
            for mode, box in boxes.items():
                row = reading(case, measure_rois(left, right, calib, [box])[0])
                row["roi"] = box.as_list()
                modes[mode].append(row)
                print(json.dumps({"calibration": cal_name, "mode": mode, **row}), flush=True)
            row = whole_frame(case, left, right, calib)
            modes["whole_frame"].append(row)
            print(json.dumps({"calibration": cal_name, "mode": "whole_frame", **row}), flush=True)
        out["runs"][cal_name] = {mode: {"summary": summary(rows), "rows": rows} for mode, rows in modes.items()}
    return out


def table(result: dict[str, Any]) -> str:
    lines = ["| calibration | mode | measured | sound | sound MAE | sound max | sound wrong > 1 mm | trusted | "
             "MAE all | MAE in range | <= 1 sigma | <= 3 sigma | median z | wrong > 1 mm, no doubt flag | "
             "core measured | false finds (sound) |",
             "|" + "---|" * 16]
    for cal_name, modes in result["runs"].items():
        for mode, block in modes.items():
            s = block["summary"]
            lines.append(f"| {cal_name} | {mode} | {s['measured']}/{s['n']} | {s['sound']} | {s['sound_mae_mm']} | "
                         f"{s['sound_max_mm']} | {s['sound_wrong_by_1mm']} | {s['trusted']} | {s['mae_mm']} | "
                         f"{s['mae_in_range_mm']} | {s.get('within_1_sigma', '-')} | {s['within_3_sigma']} | "
                         f"{s.get('median_z', '-')} | {s['wrong_by_1mm_unflagged']} | "
                         f"{s['core_measured']} | {s.get('false_reports', '-')} "
                         f"({s.get('false_reports_sound', '-')}) |")
    return "\n".join(lines)


def resummarise(path: Path) -> dict[str, Any]:
    """A saved run with its summaries computed again from its rows (after a summary field was added)."""
    result: dict[str, Any] = json.loads(path.read_text())
    for modes in result["runs"].values():
        for block in modes.values():
            block["summary"] = summary(block["rows"])
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--grow", type=float, nargs="*", default=[0.15, 0.3, 0.5])
    parser.add_argument("--no-chessboard", action="store_true", help="only the true calibration")
    parser.add_argument("--out", type=Path, default=Path("bench/out/foreign.json"))
    parser.add_argument("--table-only", action="store_true", help="print the table of the saved --out run")
    args = parser.parse_args()
    if args.table_only:
        print(table(resummarise(args.out)))
        return
    if not (args.data / "cases.json").is_file():
        parser.error(f"{args.data} holds no cases.json (the foreign stereo sample)")
    result = run(args.data, args.grow, not args.no_chessboard)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(table(result))


if __name__ == "__main__":
    main()
