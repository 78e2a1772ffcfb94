"""The foreign stereo sample as a test set (issue 10): frames from an independent renderer, with its rig's
true calibration, measured through the real JPEG files with a tight and a patrol ROI, and as a whole frame.

What is pinned (tolerances in ``tests/tolerances.py``, chosen from ``bench/foreign.py``'s run):
- how many of the 16 frames give a reading, and how many of those readings are sound (no
  ``shape_inconsistent``, no ``left_right_disagree``);
- every sound reading is within ``FOREIGN_SOUND_MM`` of the truth: a wrong radius never goes out without
  a flag;
- the median error of the sound readings is within ``FOREIGN_SOUND_MEDIAN_MM``: adding 0.1 mm to every
  radius fails this;
- the reported sigma covers the error (|error| <= 3 sigma) for at least ``FOREIGN_MIN_WITHIN_3_SIGMA`` of
  the readings, and is not merely wide (the median |error| / sigma at least ``FOREIGN_MIN_MEDIAN_Z``);
- the core tube, with the tight box: how many readings measure it, each within ``FOREIGN_CORE_MM``, the
  median within ``FOREIGN_CORE_MEDIAN_MM``.
"""

from __future__ import annotations

import json
from typing import Any

import cv2
import numpy as np
import pytest

from app.core.vocabulary import UNSOUND  # a reading without these is "sound"
from tests.conftest import SHARED
from tests.tolerances import (
    FOREIGN_CORE_MEDIAN_MM,
    FOREIGN_CORE_MM,
    FOREIGN_MIN_CORES_TIGHT,
    FOREIGN_MIN_CORES_WHOLE,
    FOREIGN_MIN_MEASURED_PATROL,
    FOREIGN_MIN_MEASURED_TIGHT,
    FOREIGN_MIN_MEASURED_WHOLE,
    FOREIGN_MIN_MEDIAN_Z,
    FOREIGN_MIN_SOUND_PATROL,
    FOREIGN_MIN_SOUND_TIGHT,
    FOREIGN_MIN_TRUSTED_TIGHT,
    FOREIGN_MIN_WITHIN_3_SIGMA,
    FOREIGN_SOUND_MEDIAN_MM,
    FOREIGN_SOUND_MM,
)

FOREIGN = SHARED / "data" / "foreign-stereo"


def _cases() -> list[dict[str, Any]]:
    path = FOREIGN / "cases.json"
    return json.loads(path.read_text())["cases"] if path.is_file() else []


@pytest.fixture(scope="module")
def foreign_calibration():
    if not (FOREIGN / "calib_true.yml").is_file():
        pytest.skip(f"the foreign stereo sample is not at {FOREIGN}")
    from app.core.vision.camera import load_calibration

    return load_calibration(FOREIGN / "calib_true.yml").rectified()


def _measure(case: dict[str, Any], calib: Any, grow: float) -> Any:
    from app.core.vision.measure import measure_rois
    from bench.foreign import grown

    left = cv2.imread(str(FOREIGN / case["left"]))
    right = cv2.imread(str(FOREIGN / case["right"]))
    assert left is not None and right is not None, f"{case['id']}: the sample's JPEG files do not decode"
    roi = grown(case["roi"], grow, (left.shape[1], left.shape[0]))
    return measure_rois(left, right, calib, [roi])[0]


@pytest.fixture(scope="module")
def tight(foreign_calibration) -> dict[str, Any]:
    return {c["id"]: _measure(c, foreign_calibration, 0.0) for c in _cases()}


@pytest.fixture(scope="module")
def patrol(foreign_calibration) -> dict[str, Any]:
    return {c["id"]: _measure(c, foreign_calibration, 0.15) for c in _cases()}


def _check(outcomes: dict[str, Any], minimum: int, minimum_sound: int) -> None:
    from app.core.vision.errors import VisionError

    truth = {c["id"]: c for c in _cases()}
    measured = {k: m for k, m in outcomes.items() if not isinstance(m, VisionError)}
    assert len(measured) >= minimum, {k: str(m) for k, m in outcomes.items() if isinstance(m, VisionError)}
    sound = {k: m.radius_mm - truth[k]["radius_mm"] for k, m in measured.items() if not UNSOUND & set(m.flags)}
    assert len(sound) >= minimum_sound, {k: m.flags for k, m in measured.items()}
    wrong = {k: round(err, 3) for k, err in sound.items() if abs(err) > FOREIGN_SOUND_MM}
    assert not wrong, f"sound readings off by more than {FOREIGN_SOUND_MM} mm: {wrong}"
    median = float(np.median(list(sound.values())))
    assert abs(median) <= FOREIGN_SOUND_MEDIAN_MM, f"median error of the sound readings {median:+.3f} mm: {sound}"
    z = {k: round(abs(m.radius_mm - truth[k]["radius_mm"]) / m.uncertainty_mm, 1) for k, m in measured.items()}
    within = sum(v <= 3.0 for v in z.values()) / len(z)
    assert within >= FOREIGN_MIN_WITHIN_3_SIGMA, f"|error| <= 3 sigma for {within:.0%} of readings: {z}"
    assert float(np.median(list(z.values()))) >= FOREIGN_MIN_MEDIAN_Z, f"sigma wider than the errors: {z}"
    for k, m in outcomes.items():
        if isinstance(m, VisionError):
            assert str(m), f"{k}: a failure must say why"


# The three ways of measuring the sample each take minutes on this 2-core machine (most of it in the boxes that give
# nothing, searched three times): each has its own xdist group, so that they run side by side, not one after another
# on one process (conftest.py would put the whole module in one group).
TIGHT, PATROL, WHOLE = (pytest.mark.xdist_group(f"foreign-{name}") for name in ("tight", "patrol", "whole"))


@TIGHT
def test_foreign_sample_tight_roi(tight: dict[str, Any]) -> None:
    _check(tight, FOREIGN_MIN_MEASURED_TIGHT, FOREIGN_MIN_SOUND_TIGHT)


@TIGHT
def test_foreign_sample_scores_count_the_measured_core(tight: dict[str, Any]) -> None:
    """A side pair is a bobbin by its core tube on its axis. The localiser looks for the stub on a quarter-size
    image and misses the sample's short tubes; the core the measurement then finds counts in the score, so most
    readings are not flagged ``low_match_score``."""
    from app.core.vision.errors import VisionError
    from app.core.vocabulary import Flag

    measured = {k: m for k, m in tight.items() if not isinstance(m, VisionError)}
    trusted = [k for k, m in measured.items() if not {Flag.LOW_MATCH_SCORE, *UNSOUND} & set(m.flags)]
    scores = {k: (round(m.match_score, 3), m.flags) for k, m in measured.items()}
    assert len(trusted) >= FOREIGN_MIN_TRUSTED_TIGHT, scores
    for k, m in measured.items():  # the score reported is the one the flag was decided by
        assert (m.match_score < 0.8) == (Flag.LOW_MATCH_SCORE in m.flags), (k, m.match_score, m.flags)


@TIGHT
def test_foreign_sample_cores_tight_roi(tight: dict[str, Any]) -> None:
    """The core tube shows in every frame: measured in most readings, each near the truth."""
    from app.core.vision.errors import VisionError

    truth = {c["id"]: c for c in _cases()}
    cores = {k: m.core_radius_mm - truth[k]["core_radius_mm"] for k, m in tight.items()
             if not isinstance(m, VisionError) and m.core_source == "measured" and m.core_radius_mm is not None}
    assert len(cores) >= FOREIGN_MIN_CORES_TIGHT, cores
    wrong = {k: round(err, 3) for k, err in cores.items() if abs(err) > FOREIGN_CORE_MM}
    assert not wrong, f"cores off by more than {FOREIGN_CORE_MM} mm: {wrong}"
    median = float(np.median(list(cores.values())))
    assert abs(median) <= FOREIGN_CORE_MEDIAN_MM, f"median core error {median:+.3f} mm: {cores}"


@PATROL
def test_foreign_sample_patrol_roi(patrol: dict[str, Any]) -> None:
    _check(patrol, FOREIGN_MIN_MEASURED_PATROL, FOREIGN_MIN_SOUND_PATROL)


@pytest.fixture(scope="module")
def whole(foreign_calibration) -> dict[str, Any]:
    """Per frame: the whole frame's reading of the target (or the error), the bobbins it reported that are none
    of the frame's, and every reading of one of the frame's bobbins (target, neighbour, stacked) with its truth."""
    from app.core.vision.errors import NoBobbinError, VisionError
    from app.core.vision.measure import measure_stereo
    from bench.foreign import is_of

    out = {}
    for case in _cases():
        left = cv2.imread(str(FOREIGN / case["left"]))
        right = cv2.imread(str(FOREIGN / case["right"]))
        try:
            found = measure_stereo(left, right, foreign_calibration).bobbins
        except VisionError as exc:
            out[case["id"]] = (exc, [], [])
            continue
        target = [m for m in found if is_of(m, case["bobbins"][0])]
        false = [m for m in found if not any(is_of(m, b) for b in case["bobbins"])]
        known = [(m, b) for m in found for b in case["bobbins"] if is_of(m, b)]
        out[case["id"]] = (target[0] if target else NoBobbinError("target not among the bobbins reported"), false,
                           known)
    return out


@WHOLE
def test_foreign_sample_whole_frame(whole: dict[str, Any]) -> None:
    """Without a box: the target is found in most frames, within the same tolerances; a bobbin that is none of
    the frame's is never reported sound."""
    from app.core.vision.errors import VisionError

    _check({k: v[0] for k, v in whole.items()}, FOREIGN_MIN_MEASURED_WHOLE, FOREIGN_MIN_MEASURED_WHOLE)
    # Each reading names its package's box (not the window that found it): most of it is the target's package.
    truth = {c["id"]: c for c in _cases()}
    for k, (m, *_) in whole.items():
        if isinstance(m, VisionError):
            continue
        x, y, w, h = m.roi
        tx, ty, tw, th = truth[k]["package_roi"]
        inter = max(0, min(x + w, tx + tw) - max(x, tx)) * max(0, min(y + h, ty + th) - max(y, ty))
        assert inter >= 0.6 * w * h, (k, m.roi, truth[k]["package_roi"])
    false_sound = {k: [round(m.radius_mm, 1) for m in v[1] if not UNSOUND & set(m.flags)] for k, v in whole.items()}
    assert not any(false_sound.values()), f"sound readings of no bobbin in the frame: {false_sound}"


@WHOLE
def test_foreign_sample_whole_frame_cores(whole: dict[str, Any]) -> None:
    """Every core the whole frames measure, of any of the frame's bobbins, is near its truth: a neighbour's core is
    a margin the MES reads too (c009's neighbour read a 31.5 mm "tube" on the brick wall above its 19.4 mm one)."""
    cores = {f"{k}:{b['role']}": round(m.core_radius_mm - b["core_radius_mm"], 3) for k, v in whole.items()
             for m, b in v[2] if m.core_source == "measured" and m.core_radius_mm is not None}
    wrong = {k: err for k, err in cores.items() if abs(err) > FOREIGN_CORE_MM}
    assert len(cores) - len(wrong) >= FOREIGN_MIN_CORES_WHOLE, cores
    assert not wrong, f"cores off by more than {FOREIGN_CORE_MM} mm: {wrong}"


@PATROL
def test_foreign_failure_names_the_stage(foreign_calibration) -> None:
    """A box around bare wall: the error says that neither localiser found a package there."""
    from app.core.vision.errors import NoBobbinError
    from app.core.vision.localise import Roi
    from app.core.vision.measure import measure_rois

    case = _cases()[0]
    left = cv2.imread(str(FOREIGN / case["left"]))
    right = cv2.imread(str(FOREIGN / case["right"]))
    outcome = measure_rois(left, right, foreign_calibration, [Roi(1500, 700, 300, 300)])[0]
    assert isinstance(outcome, NoBobbinError)
    assert "ROI 1500,700,300,300" in str(outcome)
    assert "no closed bobbin outline" in str(outcome) or "cell" in str(outcome)


def test_sample_paths_exist() -> None:
    if not FOREIGN.is_dir():
        pytest.skip(f"the foreign stereo sample is not at {FOREIGN}")
    assert all((FOREIGN / c["left"]).is_file() and (FOREIGN / c["right"]).is_file() for c in _cases())
