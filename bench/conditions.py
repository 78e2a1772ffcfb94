"""The measurement under the conditions of issue 10's harder set, on the project's own renderer.

    .venv/bin/python -m bench.conditions [--seeds 6] [--first-seed 300] [--out bench/out/conditions.json]
                                         [--only CONDITION ...]

The hidden harder set holds motion blur, unequal exposure of the two eyes, low light, near-uniform yarn, bobbins
near and far, backlight, three or four stacked, and more. This renders each of them (``synth.Imaging``'s
``motion_blur_px``, ``exposure``, ``sharpen``; the scene's yarn, wall, light, sheen, distance and stack) on the same
``bench_scene`` draws, lab and workshop alternating, and
measures every render once in its target's patrol box with the true calibration, so that what a condition costs
shows against the plain renders of the same scenes. It is not the harder set: it says which conditions break
the pipeline on this renderer, and by how much, not how a camera's frames will fare.

Per condition: how many renders give a reading, how many of those are sound (no ``shape_inconsistent``, no
``left_right_disagree``), the sound readings' MAE and worst error, the share of readings within 3 sigma,
readings more than 1 mm wrong without an unsound flag, and of the readings that measured their core tube, how
many did and their core MAE and worst core error.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from app.core.vision.errors import VisionError
from app.core.vision.localise import Roi
from app.core.vision.measure import measure_rois
from app.core.vocabulary import UNSOUND, CoreSource  # a reading without UNSOUND flags is "sound"
from app.simulation.synth import Imaging, Scene, bench_scene, bobbin_roi, hbvcam_truth, render_stereo

Change = Callable[[Scene, Imaging], tuple[Scene, Imaging]]


def _yarn(scene: Scene, **fields: Any) -> Scene:
    return replace(scene, bobbins=[replace(scene.bobbins[0], **fields), *scene.bobbins[1:]])


def _at_distance(scene: Scene, distance_mm: float) -> Scene:
    """The whole scene moved along the optical axis so that the target's axis is ``distance_mm`` away, its
    image position kept (x and y scaled with the depth), the wall kept as far behind it."""
    scale = distance_mm / scene.bobbins[0].centre_mm[2]
    moved = [replace(b, centre_mm=(b.centre_mm[0] * scale, b.centre_mm[1] * scale, b.centre_mm[2] * scale))
             for b in scene.bobbins]
    behind = scene.background_mm - scene.bobbins[0].centre_mm[2]
    return replace(scene, bobbins=moved, background_mm=distance_mm + behind)


def _stacked(scene: Scene) -> Scene:
    """The target with a bobbin on the creel peg directly above and below it (three stacked, as creels of three
    or four hold them), nothing else of the scene changed."""
    target = scene.bobbins[0]
    pitch = target.core_length_mm + 20.0
    x, y, z = target.centre_mm
    others = [replace(target, centre_mm=(x, y + sign * pitch, z), package_radius_mm=target.package_radius_mm * f,
                      yarn_rgb=(0.85, 0.92, 0.80)) for sign, f in ((-1.0, 0.8), (1.0, 1.1))]
    kept = [b for b in scene.bobbins[1:] if abs(b.centre_mm[0] - x) > 2.0 * target.package_radius_mm]
    return replace(scene, bobbins=[target, *others, *kept])


CONDITIONS: dict[str, Change] = {
    "plain": lambda s, i: (s, i),
    "motion blur 3 px": lambda s, i: (s, replace(i, motion_blur_px=3.0)),
    "motion blur 6 px": lambda s, i: (s, replace(i, motion_blur_px=6.0)),
    "right eye 0.6x exposure": lambda s, i: (s, replace(i, exposure=(1.0, 0.6))),
    "right eye 1.6x exposure": lambda s, i: (s, replace(i, exposure=(1.0, 1.6))),
    "low light (0.15x, noise 3)": lambda s, i: (s, replace(i, exposure=(0.15, 0.15), noise_sigma=3.0)),
    "camera sharpening 0.8": lambda s, i: (s, replace(i, sharpen=0.8)),
    "near-uniform yarn": lambda s, i: (_yarn(s, texture_contrast=0.01), i),
    "grey yarn on a grey wall": lambda s, i: (_yarn(replace(s, background_rgb=(0.45, 0.47, 0.50)),
                                                    yarn_rgb=(0.52, 0.53, 0.55), texture_contrast=0.03), i),
    # Added 2026-12-22, after the sample's frames were tuned on: more of the harder set's conditions.
    "backlight (bright wall, light behind)": lambda s, i: (replace(s, background_rgb=(0.93, 0.93, 0.90),
                                                                   light_dir=(0.3, -0.4, 1.0)), i),
    "light from the camera": lambda s, i: (replace(s, light_dir=(0.0, 0.0, -1.0)), i),
    "light from the right": lambda s, i: (replace(s, light_dir=(1.0, -0.2, -0.3)), i),
    "near (430 mm)": lambda s, i: (_at_distance(s, 430.0), i),
    "far (950 mm)": lambda s, i: (_at_distance(s, 950.0), i),
    "three stacked": lambda s, i: (_stacked(s), i),
    # Added 2026-12-24 (stop 34): specular sheen, which the renderer did not draw before (``Scene.specular``).
    "specular sheen": lambda s, i: (replace(s, specular=0.5), i),
    "sheen, light from behind right": lambda s, i: (replace(s, specular=0.6, light_dir=(0.9, -0.2, 0.4)), i),
    "sheen on dark yarn": lambda s, i: (_yarn(replace(s, specular=0.5, shininess=60.0), yarn_rgb=(0.22, 0.26, 0.45)),
                                        i),
}


def draws(seeds: int, first: int) -> list[tuple[int, str, float, float]]:
    """(seed, kind, radius mm, distance mm) of each scene: radius 35-110 mm, distance 480-820 mm."""
    out = []
    for seed in range(first, first + seeds):
        rng = np.random.default_rng(seed)
        out.append((seed, "lab" if seed % 2 else "workshop", float(rng.uniform(35, 110)),
                    float(rng.uniform(480, 820))))
    return out


def run(seeds: int, first: int, only: list[str] | None = None) -> dict[str, Any]:
    cv2.setNumThreads(1)
    cal = hbvcam_truth()
    chosen = {name: change for name, change in CONDITIONS.items() if only is None or name in only}
    rows: list[dict[str, Any]] = []
    for seed, kind, radius, distance in draws(seeds, first):
        base_scene, base_imaging = bench_scene(kind, radius, distance, seed)
        for name, change in chosen.items():
            scene, imaging = change(base_scene, base_imaging)
            roi = Roi(*bobbin_roi(scene.bobbins[0], cal))  # the changed scene's: a move changes the box
            render = render_stereo(cal, scene, imaging)
            m = measure_rois(render.left, render.right, cal, [roi])[0]
            row: dict[str, Any] = {"condition": name, "seed": seed, "kind": kind, "radius_mm": round(radius, 2),
                                   "distance_mm": round(distance, 1)}
            if isinstance(m, VisionError):
                row["error"] = str(m)
            else:
                row.update(err_mm=round(m.radius_mm - radius, 4), sigma_mm=round(m.uncertainty_mm, 4),
                           flags=[str(f) for f in m.flags])
                if m.core_source == CoreSource.MEASURED and m.core_radius_mm is not None:
                    row["core_err_mm"] = round(m.core_radius_mm - scene.bobbins[0].core_radius_mm, 4)
            print(json.dumps(row), flush=True)
            rows.append(row)
    return {"date": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()}, {os.cpu_count()} cores",
            "rows": rows, "summary": {name: summary([r for r in rows if r["condition"] == name]) for name in chosen}}


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    measured = [r for r in rows if "err_mm" in r]
    sound = [r for r in measured if not UNSOUND & set(r["flags"])]
    z = [abs(r["err_mm"]) / max(r["sigma_mm"], 1e-9) for r in measured]
    cores = [r["core_err_mm"] for r in measured if "core_err_mm" in r]  # the core tube measured, any reading
    return {
        "n": len(rows), "measured": len(measured), "sound": len(sound),
        "sound_mae_mm": round(statistics.fmean(abs(r["err_mm"]) for r in sound), 3) if sound else None,
        "sound_max_mm": round(max(abs(r["err_mm"]) for r in sound), 3) if sound else None,
        "within_3_sigma": round(sum(v <= 3.0 for v in z) / len(z), 2) if z else None,
        "sound_wrong_by_1mm": sum(abs(r["err_mm"]) > 1.0 for r in sound),
        "cores": len(cores), "core_mae_mm": round(statistics.fmean(abs(c) for c in cores), 3) if cores else None,
        "core_max_mm": round(max(abs(c) for c in cores), 3) if cores else None,
    }


def table(result: dict[str, Any]) -> str:
    lines = ["| condition | measured | sound | sound MAE mm | sound max mm | within 3 sigma | sound, wrong > 1 mm "
             "| cores measured | core MAE mm | core max mm |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, s in result["summary"].items():
        lines.append(f"| {name} | {s['measured']}/{s['n']} | {s['sound']} | {s['sound_mae_mm']} | "
                     f"{s['sound_max_mm']} | {s['within_3_sigma']} | {s['sound_wrong_by_1mm']} | {s['cores']} | "
                     f"{s['core_mae_mm']} | {s['core_max_mm']} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=6, help="scenes, each rendered once per condition")
    parser.add_argument("--first-seed", type=int, default=300)
    parser.add_argument("--out", type=Path, default=Path("bench/out/conditions.json"))
    parser.add_argument("--only", action="append", default=None, metavar="CONDITION",
                        help="run only this condition (repeatable); the names are the table's")
    args = parser.parse_args()
    if args.seeds < 1:
        parser.error("--seeds must be at least 1")
    unknown = sorted(set(args.only or []) - set(CONDITIONS))
    if unknown:
        parser.error(f"unknown condition(s) {unknown}; known: {sorted(CONDITIONS)}")
    result = run(args.seeds, args.first_seed, args.only)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(table(result))


if __name__ == "__main__":
    main()
