"""The measurement pipeline: one stereo pair in, one typed result per bobbin out.

left image -> candidate cells scored by the centroid-distance template (``localise``)
           -> package rows and coarse silhouette (the cell's outline)
           -> sub-pixel silhouette lines in both eyes, rectified (``silhouettes``, ``edges``)
           -> four tangent planes -> axis and radius (``solver``), with propagated uncertainty; the sides'
              alternatives where the eyes disagree (``silhouettes.consistent_sides``)
           -> the core tube: one radius about the package's axis that fits all four of its lines (``core_tube``)
           -> quality flags.
The same bobbin is found in the right image among its own candidates, along the epipolar band: the
rectified rows must overlap and the disparity must fall in the search range (``match``). The sides' bends
(``straightness``) decide which of each side's alternatives stand and feed the shape rule (``shape``).
Where no closed cell can be measured, the package is looked for as a pair of straight sides
(``side_pairs``), the right eye along its rectified rows.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from app.core.vision.bobbin import side_bias_mm
from app.core.vision.boxes import ROI_PAIR_TRIES, ROI_RETRY_GROWS, measure_roi, measure_rois
from app.core.vision.camera import StereoCalibration
from app.core.vision.errors import MethodError, NoBobbinError, VisionError
from app.core.vision.localise import Candidate, Roi, locate_bobbins
from app.core.vision.match import rectified_band
from app.core.vision.planes import Planes, to_gray_float
from app.core.vision.reading import METHODS, BobbinMeasurement, MeasureOptions, MeasureResult
from app.core.vision.side_pairs import locate_pairs
from app.core.vision.trace import Trace
from app.core.vision.trial import (
    Prepared,
    dedupe,
    not_stubs,
    outcome_note,
    plausible_stands,
    prepare,
    side_pair_stands,
    try_candidate,
    window_stands,
)
from app.core.vocabulary import UNSOUND, Method

__all__ = [  # the measurement's public face: what the service, the worker, the CLI and the benchmarks use
    "METHODS",
    "ROI_PAIR_TRIES",
    "ROI_RETRY_GROWS",
    "WINDOW_PX",
    "BobbinMeasurement",
    "MeasureOptions",
    "MeasureResult",
    "Planes",
    "frame_windows",
    "measure_rois",
    "measure_stereo",
    "side_bias_mm",
    "to_gray_float",
]


def measure_stereo(left: NDArray[np.uint8], right: NDArray[np.uint8], calib: StereoCalibration,
                   rois: list[Roi] | None = None, options: MeasureOptions | None = None,
                   traces: list[Trace] | None = None) -> MeasureResult:
    """Measure every bobbin in a stereo pair (BGR or grey, raw, unrectified).

    With ``rois`` (raw left-image boxes, one per spindle) the best candidate inside each box is measured
    and reported in the order given; otherwise every bobbin found is reported, top to bottom. Raises a
    ``VisionError`` subclass when the input cannot give a single measurement. With ``traces``, what each
    ROI (or the whole frame) saw is appended to it, also when it raises.
    """
    t0 = time.perf_counter()
    options = options or MeasureOptions()
    if rois:
        outcomes = measure_rois(left, right, calib, rois, options, traces)
        for outcome in outcomes:
            if isinstance(outcome, VisionError):
                raise outcome
        results = [o for o in outcomes if isinstance(o, BobbinMeasurement)]
        return MeasureResult(results, options.method, (time.perf_counter() - t0) * 1000.0)
    trace = None
    if traces is not None:
        trace = Trace()
        traces.append(trace)
    prep = prepare(left, right, calib, options)
    right_cands = locate_bobbins(right, prep.template, min_score=0.5 * options.min_match_score)
    cands = locate_bobbins(left, prep.template, min_score=options.min_match_score)
    reasons: list[str] = []
    results = []
    unmeasured: list[tuple[tuple[int, int, int, int], str]] = []

    def attempt(what: str, cand: Candidate, right_cands: list[Candidate], cands: list[Candidate],
                stands: Callable[[BobbinMeasurement, MeasureOptions], None]) -> None:
        m = _attempt(what, cand, right_cands, cands, prep, options, trace, reasons, stands, unmeasured)
        if m is not None:
            results.append(m)

    for cand in cands:
        attempt("cell", cand, right_cands, cands, plausible_stands)
    if not results:
        # Issue 10: no cell gave a bobbin; look for packages as pairs of straight sides. Such a candidate is
        # weaker evidence than a closed cell, so its reading is held to ``side_pair_stands``.
        pairs = not_stubs(locate_pairs(left, min_score=WHOLE_FRAME_PAIR_SCORE), cands, reasons, trace)
        pairs = pairs[:WHOLE_FRAME_PAIRS]
        for cand in pairs:
            band, span = rectified_band(cand.bbox, prep.calib, options.search_range_mm)
            right_pairs = locate_pairs(right, roi=band, distinct=False, span=span)
            attempt("side pair", cand, right_pairs, pairs, side_pair_stands)
    results = dedupe(results)
    if not unmeasured and all(UNSOUND & set(m.flags) for m in results):
        # Nothing found, or only readings whose geometry does not hold together (often not the bobbin at
        # all: a core stub between stacked packages, a pair spanning two objects): search the frame in
        # windows. A window's reading of an axis already reported does not replace that reading.
        results = dedupe(_window_search(left, right, prep, options, trace, reasons), keep=results)
    if not results and unmeasured:
        raise MethodError(f"{len(unmeasured)} bobbin(s) found, none measurable by {options.method}: "
                          f"{unmeasured[0][1]}")
    if not results:
        detail = f"; {len(reasons)} candidate outline(s): {reasons[0]}" if reasons else ""
        if trace is not None:
            trace.note(f"FAILED: no bobbin found in the image{detail}")
        raise NoBobbinError(f"no bobbin found in the image{detail}")
    results.sort(key=lambda m: (m.roi[1], m.roi[0]))
    if trace is not None:
        trace.notes.extend(outcome_note(m) for m in results)
    return MeasureResult(results, options.method, (time.perf_counter() - t0) * 1000.0, unmeasured)


WINDOW_PX = 800  # a window of the whole-frame search: holds the widest package of the working range (120 mm at


# 540 mm is ~670 px at the rig's 1500 px focal length), and a few neighbours' parts, as a patrol box grown by 50 %
# does; windows overlap by half, so that a package up to 400 px wide lies wholly inside one


def _attempt(what: str, cand: Candidate, right_cands: list[Candidate], cands: list[Candidate], prep: Prepared,
             options: MeasureOptions, trace: Trace | None, reasons: list[str],
             stands: Callable[[BobbinMeasurement, MeasureOptions], None],
             unmeasured: list[tuple[tuple[int, int, int, int], str]]) -> BobbinMeasurement | None:
    """One whole-frame candidate tried (``trial.try_candidate``). Where a baseline method fails on it, its
    geometric reading says whether a bobbin is there at all; if so it is listed in ``unmeasured`` with the
    method's reason (never silently dropped, issue 14)."""
    try:
        return try_candidate(what, cand, right_cands, cands, prep, options, None, trace, reasons, stands)
    except MethodError as exc:
        found = try_candidate(what, cand, right_cands, cands, prep, replace(options, method=Method.GEOMETRIC),
                              None, None, [], stands)
        if found is not None:
            unmeasured.append((found.roi, f"{options.method}: {exc}"))
        return None


def frame_windows(width: int, height: int) -> list[Roi]:
    """Full-height windows across a (width x height) image, ``WINDOW_PX`` wide, overlapping by half."""
    if width <= WINDOW_PX:
        return [Roi(0, 0, width, height)]
    step = WINDOW_PX // 2
    xs = [*range(0, width - WINDOW_PX, step), width - WINDOW_PX]
    return [Roi(x, 0, WINDOW_PX, height) for x in xs]


def _window_search(left: NDArray[np.uint8], right: NDArray[np.uint8], prep: Prepared, options: MeasureOptions,
                   trace: Trace | None, reasons: list[str]) -> list[BobbinMeasurement]:
    """The whole frame as a row of patrol boxes (``frame_windows``), each searched as an ROI is.

    Issue 10: in a whole frame a side runs on past its package along collinear wall and shadow edges, so the
    true pair scores low against the frame's other pairs (c008's 0.36 whole, 0.87 in its box) and the whole
    frame's score bar drops it; inside a box it ranks by its size among fewer competitors and is tried on the
    box's budget. A box is a hint a patrol plan gives; here none was given, so every reading must hold as a
    side pair's does and show its core tube (``window_stands``), a closed cell's included. It
    costs seconds a frame (each window may try ``ROI_PAIR_TRIES`` pairs), so it runs only where the frame's own
    search found nothing sound; the patrol worker always measures in boxes and never gets here."""
    found: list[BobbinMeasurement] = []
    for roi in frame_windows(left.shape[1], left.shape[0]):
        if trace is not None:
            trace.box("left", (roi.x, roi.y, roi.w, roi.h), "window", "roi")
        try:
            found.append(measure_roi(roi, left, right, prep, options, trace, cell_stands=window_stands,
                                      pair_stands=window_stands, reported=None))
        except MethodError:
            continue  # no baseline reading in that window; the geometric search above already reported none
        except NoBobbinError as exc:
            reasons.append(f"window {','.join(map(str, roi.as_list()))}: {str(exc)[:200]}")
    return found


WHOLE_FRAME_PAIRS = 12  # side pairs measured at most in a whole frame, best score first


WHOLE_FRAME_PAIR_SCORE = 0.45  # ... and at least this score (a clean package without a visible core: 0.7)
