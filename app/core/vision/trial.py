"""A candidate tried and held to rules: the frame's prepared inputs, the rules a reading must meet to stand
(a plausible bobbin; for a side pair, eyes that agree and a clean outline; in a window, a core tube), the
candidates that are another's core stub, and readings of one axis merged. Shared by the patrol boxes
(``boxes``) and the whole frame (``measure``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.core.vision import baselines, methods
from app.core.vision.bobbin import continued, measure_candidate
from app.core.vision.camera import StereoCalibration, check_pair
from app.core.vision.errors import MethodError, NoBobbinError, VisionError
from app.core.vision.localise import Candidate, Roi, load_template
from app.core.vision.planes import Planes
from app.core.vision.reading import BobbinMeasurement, MeasureOptions, plausible
from app.core.vision.trace import Trace
from app.core.vocabulary import CoreSource, Flag, Shape

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Prepared:
    """What every candidate of one frame reads: the rectified calibration, the bobbin template, both eyes'
    planes and, for the SGBM baseline, the depth map."""

    calib: StereoCalibration
    template: FloatArray
    gray_l: Planes
    gray_r: Planes
    sgbm: baselines.SgbmDepth | None


def prepare(left: NDArray[np.uint8], right: NDArray[np.uint8], calib: StereoCalibration,
            options: MeasureOptions) -> Prepared:
    check_pair(left, right, calib)
    if calib.image_size is None:
        calib = calib.with_image_size((left.shape[1], left.shape[0]))
    calib = calib.rectified()
    template = options.template if options.template is not None else load_template()
    sgbm = baselines.SgbmDepth.compute(left, right, calib) if methods.method(options.method).needs_depth else None
    return Prepared(calib, template, Planes(left), Planes(right), sgbm)


def plausible_stands(m: BobbinMeasurement, options: MeasureOptions) -> None:
    """Raise ``NoBobbinError`` unless the reading is at a bobbin's distance with a bobbin's radius."""
    if not plausible(m, options):
        raise NoBobbinError(f"outline at {m.distance_mm:.0f} mm with radius {m.radius_mm:.1f} mm is not a bobbin")


def side_pair_stands(m: BobbinMeasurement, options: MeasureOptions) -> None:
    """Raise ``NoBobbinError`` unless a reading from a side pair can stand: a plausible bobbin, both eyes
    agree on its radius and its outline is a clean cylinder or cone. A side pair is weaker evidence than a
    closed cell; where the geometry does not hold together it is far more often the wrong outline (a
    neighbour's side, a shadow edge, the core) than a damaged package, and no reading is better than a
    wrong one."""
    plausible_stands(m, options)
    if Flag.LEFT_RIGHT_DISAGREE in m.flags:
        raise NoBobbinError(f"the two eyes' tangent pairs disagree on the radius (solved {m.radius_mm:.2f} mm, "
                            "left_right_disagree)")
    if m.shape == Shape.UNKNOWN:
        raise NoBobbinError(f"the outline is not a clean package ({m.shape_reason})")


def window_stands(m: BobbinMeasurement, options: MeasureOptions) -> None:
    """A window's reading (``_window_search``) stands as a side pair's does and where its core tube was
    measured: the core stubs on the package's axis are the paper's bobbin signature, and without a patrol box
    a pair of straight sides alone can be anything (on the foreign sample, c003's moon-textured wall gave a
    13.4 mm "package" at 817 mm whose eyes agreed and whose sides were straight). ``measure_candidate`` asks before
    the core tube is looked for, when no reading carries ``core_not_visible`` yet; the final reading is asked
    again."""
    side_pair_stands(m, options)
    if Flag.CORE_NOT_VISIBLE in m.flags:
        raise NoBobbinError("no core tube on the package's axis (a window's find must show one)")


STUB_CELL_SCORE = 0.9  # a cell this like the bobbin template is one package's outline


STUB_END_REACH = 0.12  # ... and its stub begins within this share of the cell's width of where the cell ends


def _stub_of(pair: Candidate, cell: Candidate) -> bool:
    """Whether side pair ``pair`` is the core stub of the package that ``cell`` outlines (raw left boxes): at
    most 0.7 of the cell's width, its axis within the cell's columns, and beginning or ending where the cell
    ends. The cell may be cut by the image border (its far side out of view): then no pair of sides makes the
    package, and its stub, whole, was measured as the package (bench.speed frame 3: 23.3 mm for 73.1 mm). Or
    cut by the box's edge, a patrol box set a third of a package to one side: the stub then reaches past the
    cell's cut side, and was measured as the package (a lab render, 20.0 mm for 62.0 mm,
    ``tests/test_pipeline.py``), so only its axis need lie within the cell's columns. The reach is tight,
    ``STUB_END_REACH`` of the cell's width: a stub emerges right at its package's end face, which the cell
    includes, while a stacked package is two core stubs (40 mm and more, a fifth of a full package's width) away."""
    x, y, w, h = pair.bbox
    cx, cy, cw, ch = cell.bbox
    if cell.score < STUB_CELL_SCORE or w > 0.7 * cw or not cx <= x + 0.5 * w <= cx + cw:
        return False
    reach = STUB_END_REACH * cw
    return abs(y - (cy + ch)) <= reach or abs(y + h - cy) <= reach


def not_stubs(pairs: list[Candidate], cells: list[Candidate], errors: list[str], trace: Trace | None
              ) -> list[Candidate]:
    """The side pairs that are no cell's core stub (``_stub_of``); each dropped one's reason in ``errors``."""
    kept = []
    for pair in pairs:
        cell = next((c for c in cells if _stub_of(pair, c)), None)
        if cell is None:
            kept.append(pair)
            continue
        reason = (f"side pair {','.join(map(str, pair.bbox))} (score {pair.score:.2f}): the core stub of the "
                  f"package outlined by cell {','.join(map(str, cell.bbox))}")
        errors.append(reason)
        if trace is not None:
            trace.note(reason)
    return kept


def roi_candidate(what: str, cand: Candidate, right_cands: list[Candidate], cands: list[Candidate],
                  prep: Prepared, options: MeasureOptions, roi: Roi | None, trace: Trace | None, errors: list[str],
                  stands: Callable[[BobbinMeasurement, MeasureOptions], None] | None = None
                  ) -> BobbinMeasurement | None:
    """``try_candidate`` in an ROI, where a baseline method's failure is one more reason in the ROI's error."""
    try:
        return try_candidate(what, cand, right_cands, cands, prep, options, roi, trace, errors, stands)
    except MethodError as exc:
        errors.append(f"{what} {','.join(map(str, cand.bbox))} (score {cand.score:.2f}): {exc}")
        return None


def try_candidate(what: str, cand: Candidate, right_cands: list[Candidate], cands: list[Candidate],
                  prep: Prepared, options: MeasureOptions, roi: Roi | None, trace: Trace | None, errors: list[str],
                  stands: Callable[[BobbinMeasurement, MeasureOptions], None] | None = None
                  ) -> BobbinMeasurement | None:
    """One candidate of an ROI (or, ``roi`` None, of the whole frame) measured and held to ``stands``, or
    None with the reason appended to ``errors`` and the candidate marked rejected in ``trace``."""
    label = f"{what} {cand.score:.2f}"
    try:
        m = continued(measure_candidate(cand, right_cands, prep.gray_l, prep.gray_r, prep.calib, options, roi,
                                    prep.sgbm, trace, stands), cand, cands)
        if stands is not None:
            stands(m, options)  # after continued: an outline that continues into another part is not clean
    except MethodError:
        raise  # the caller decides: an ROI's error, or a whole frame's unmeasured bobbin
    except VisionError as exc:
        errors.append(f"{what} {','.join(map(str, cand.bbox))} (score {cand.score:.2f}): {exc}")
        if trace is not None:
            trace.box("left", cand.bbox, label, "rejected")
            trace.note(f"{label} at {','.join(map(str, cand.bbox))}: {exc}")
        return None
    if trace is not None:
        trace.box("left", cand.bbox, label, "chosen")
    return m


def dedupe(results: list[BobbinMeasurement], keep: Sequence[BobbinMeasurement] = ()) -> list[BobbinMeasurement]:
    """Two cells of one bobbin (a split package) give the same axis: keep the better-scoring one. ``keep``:
    readings kept already, whose axes ``results`` may only add to."""
    kept: list[BobbinMeasurement] = list(keep)
    for m in sorted(results, key=lambda m: -m.match_score):
        c = np.array(m.center_mm)
        if all(np.linalg.norm(c - np.array(k.center_mm)) > 0.5 * k.radius_mm for k in kept):
            kept.append(m)
    return kept


def outcome_note(outcome: BobbinMeasurement | VisionError) -> str:
    if isinstance(outcome, VisionError):
        return f"FAILED: {outcome}"
    core = ("core not measured" if outcome.core_source != CoreSource.MEASURED
            else f"core {outcome.core_radius_mm:.2f} mm")
    return (f"radius {outcome.radius_mm:.3f} +- {outcome.uncertainty_mm:.3f} mm, {core}, distance "
            f"{outcome.distance_mm:.1f} mm, shape {outcome.shape}, flags: {', '.join(outcome.flags) or 'none'}")
