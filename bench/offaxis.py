"""Off-axis radius bias: bobbins across the whole width of the image under three lights.

    .venv/bin/python -m bench.offaxis [--radii 40 80] [--out bench/out/offaxis.json]

One bobbin per render, 640 mm from the left camera, at x = -250 ... +250 mm (the whole width of the left
image), package radius 40 and 80 mm; light from the left (the renderer's default), from the camera
("flat") and from the right. Measured in patrol mode (one ROI) with the true calibration, so that what
remains is the edge location alone. Where the view ray grazes a limb that the light barely reaches, the
limb is about as dark as the wall behind it and the blurred-step edge model reads it 1-2.6 px inside
(``app/core/vision/limb.py``); this benchmark is how that was found and how its correction is judged.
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

from app.core.vision.errors import VisionError
from app.core.vision.localise import Roi
from app.core.vision.measure import measure_rois
from app.simulation.synth import Bobbin, Imaging, Scene, bobbin_roi, hbvcam_truth, render_stereo

LIGHTS = {"left": (-0.35, -0.45, -1.0), "flat": (0.0, 0.0, -1.0), "right": (0.35, -0.45, -1.0)}
XS_MM = (-250.0, -200.0, -150.0, -100.0, 0.0, 100.0, 150.0, 200.0, 250.0)
DISTANCE_MM = 640.0


def run(radii: list[float]) -> dict[str, object]:
    cal = hbvcam_truth()
    cases = []
    for light, direction in LIGHTS.items():
        for x in XS_MM:
            for radius in radii:
                bobbin = Bobbin((x, 0.0, DISTANCE_MM), radius, 150.0, 19.0, 190.0)
                render = render_stereo(cal, Scene(bobbins=[bobbin], seed=5, light_dir=direction),
                                       Imaging(supersample=2, jpeg_quality=90))
                m = measure_rois(render.left, render.right, cal, [Roi(*bobbin_roi(bobbin, cal))])[0]
                case: dict[str, object] = {"light": light, "x_mm": x, "radius_mm": radius}
                if isinstance(m, VisionError):
                    case["error"] = str(m)
                else:
                    case.update(err_mm=round(m.radius_mm - radius, 4), sigma_mm=round(m.uncertainty_mm, 4),
                                flags=m.flags)
                print(json.dumps(case), flush=True)
                cases.append(case)
    return {"date": time.strftime("%Y-%m-%d"), "machine": platform.machine(), "cases": cases,
            "summary": summary(cases)}


# Flags that say the reading itself is in doubt (outside_working_range and near_image_border only say where
# the bobbin is: at x = +-250 mm the axis is 687 mm away).
DOUBT = {"shape_inconsistent", "left_right_disagree", "low_match_score"}


def summary(cases: list[dict[str, object]]) -> dict[str, object]:
    measured = [c for c in cases if "err_mm" in c]
    trusted = [c for c in measured if not DOUBT & set(c["flags"])]  # type: ignore[call-overload]
    errs = [abs(float(c["err_mm"])) for c in trusted]  # type: ignore[arg-type]
    z = [abs(float(c["err_mm"])) / float(c["sigma_mm"]) for c in trusted]  # type: ignore[arg-type]
    return {
        "n": len(cases), "errors": len(cases) - len(measured), "flagged_in_doubt": len(measured) - len(trusted),
        "mae_mm": round(statistics.fmean(errs), 4) if errs else None,
        "max_mm": round(max(errs), 4) if errs else None,
        "over_0_1_mm": sum(e > 0.1 for e in errs),
        "over_3_sigma": sum(v > 3.0 for v in z),
        "within_1_sigma": round(sum(v <= 1.0 for v in z) / len(z), 3) if z else None,
        "within_3_sigma": round(sum(v <= 3.0 for v in z) / len(z), 3) if z else None,
        "median_sigma_mm": round(statistics.median(float(c["sigma_mm"]) for c in trusted), 4)  # type: ignore[arg-type]
        if trusted else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--radii", type=float, nargs="+", default=[40.0, 80.0])
    parser.add_argument("--out", type=Path, default=Path("bench/out/offaxis.json"))
    args = parser.parse_args()
    result = run(args.radii)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(json.dumps(result["summary"], indent=1))


if __name__ == "__main__":
    main()
