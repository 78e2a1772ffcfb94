"""Patrol boxes (ROI mode): one outcome per spindle's box, the reading or the reason there is none.

In a box: closed cells first, then pairs of straight sides, each tried on the box's budget and held to the
box's rules (``_box_stands``); a box that gives nothing is searched again grown (``ROI_RETRY_GROWS``), its reading
counting only where the axis lies inside the box given. An ROI is a hint (issue 10).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from app.core.vision.bobbin import near_border
from app.core.vision.camera import StereoCalibration
from app.core.vision.errors import NoBobbinError, VisionError
from app.core.vision.localise import Candidate, Roi, locate_bobbins
from app.core.vision.match import epipolar_band, rectified_band
from app.core.vision.reading import BobbinMeasurement, MeasureOptions
from app.core.vision.side_pairs import locate_pairs
from app.core.vision.trace import Trace
from app.core.vision.trial import (
    Prepared,
    not_stubs,
    outcome_note,
    plausible_stands,
    prepare,
    roi_candidate,
    side_pair_stands,
)
from app.core.vocabulary import Flag

# Side pairs measured at most in one ROI before it is reported as not measurable. In a patrol box that also
# holds parts of neighbours, the pairs that span a neighbour's side, a post or the wall rank above the target
# (their score grows with their size), and each fails only at the geometry (the eyes disagree, an implausible
# distance). On the foreign sample's boxes grown by 15-50 % the target stood at tries 7-18; with 6 tries the
# box was reported unmeasurable (docs/benchmarks.md, "ROI budget"). The price is time where nothing stands:
# 20 tries of 0.35-1.5 s each on this 2-core machine (issue 11).
ROI_PAIR_TRIES = 20


def measure_rois(left: NDArray[np.uint8], right: NDArray[np.uint8], calib: StereoCalibration, rois: list[Roi],
                 options: MeasureOptions | None = None, traces: list[Trace] | None = None
                 ) -> list[BobbinMeasurement | VisionError]:
    """One outcome per ROI, in order: the measurement, or the ``VisionError`` saying why that spindle could
    not be measured. An empty creel position does not cost the other spindles of the frame their readings.
    A bad pair (sizes, calibration) or an ROI outside the image still raises for the whole frame.
    With ``traces``, one ``Trace`` per ROI is appended to it (``app.core.vision.draw`` makes the picture)."""
    options = options or MeasureOptions()
    prep = prepare(left, right, calib, options)
    for roi in rois:
        roi.check_inside(left.shape[1], left.shape[0])
    outcomes: list[BobbinMeasurement | VisionError] = []
    for roi in rois:
        trace = None
        if traces is not None:
            trace = Trace()
            traces.append(trace)
            trace.box("left", (roi.x, roi.y, roi.w, roi.h), "ROI", "roi")
        try:
            outcome: BobbinMeasurement | VisionError = _measure_box(roi, left, right, prep, options, trace)
        except VisionError as exc:
            outcome = exc
        if trace is not None:
            trace.note(outcome_note(outcome))
        outcomes.append(outcome)
    return outcomes


# Issue 10: an ROI is a hint, yet which outlines the search ranks first, where a side pair's rows end and so
# which candidates stand depend on where the box's edges fall. On the foreign sample c000 is measured in its
# tight box and in the box grown by 30 %, not in the one grown by 15 %; c015 grown by 30 % and not by 50 %; c005
# in its tight box grown by 20 %, not by 0 or 15 %. Where the box given yields no reading it is searched again
# grown by these fractions of its size on every side (the package stays wholly inside; a smaller box could
# cut it). The price is time, only where a box gives nothing: up to three searches of growing boxes instead of
# one (bench.speed: 287 -> 1604 ms per box it cannot measure, the median of six frames; with 8 side pairs tried
# in a grown box instead of 20, 1527 ms, and c000 is lost: the pairs tried are not where the time goes, the side
# maps of the grown boxes and the right eye's search bands are).
ROI_RETRY_GROWS = (0.1, 0.2)


# A reading in a box that is narrow (under this share of the box's width), short (under this share of its
# height) and shows no core tube is a core stub or a texture pair, not the spindle's package: on 72 renders of
# the project's renderer (180 boxes, bench_scene seeds 2000-2232) seven boxes of bobbins cut by the image border,
# stacked or hidden in part read their stub as the package (10.7-23.7 mm for 37.5-111.5 mm), flagged only
# core_not_visible and low_match_score. A box is drawn for a full package: a nearly empty one fills a quarter of
# its width and still shows its core, and a bare spindle's tube (an empty one, read at its core radius, as it
# should be) runs the box's height. Where the box reaches the image border (within ``border_px``) it is cut and
# its height says nothing: there narrow and coreless is enough (a bare spindle there gives no reading).
STUB_WIDTH_SHARE, STUB_HEIGHT_SHARE = 0.3, 0.5


def _box_stands(base: Callable[[BobbinMeasurement, MeasureOptions], None], roi: Roi, calib: StereoCalibration,
                inside: bool = False) -> Callable[[BobbinMeasurement, MeasureOptions], None]:
    """``base``, and then the rules of a spindle's box ``roi``: no core stub or texture pair for a package
    (``STUB_WIDTH_SHARE``); with ``inside`` (a grown box's find, a second guess), the axis inside the box and one
    more sign that this is the spindle's bobbin: its core tube, or a distance in the working range (on a render
    whose box is cut by the image's right border, the box grown by 10 % paired a texture line with a side at
    382 mm: 20.8 mm for a 98.3 mm bobbin at 618 mm, eyes agreeing, sides straight)."""
    assert calib.image_size is not None
    image_w, image_h = calib.image_size

    def stands(m: BobbinMeasurement, options: MeasureOptions) -> None:
        base(m, options)
        if inside:
            u, v = _axis_pixel(m, calib)
            if not roi.contains(u, v):
                raise NoBobbinError(f"the bobbin found there ({m.radius_mm:.1f} mm) has its axis at {u:.0f},{v:.0f}, "
                                    "outside the box given (a neighbour)")
            if Flag.CORE_NOT_VISIBLE in m.flags and Flag.OUTSIDE_WORKING_RANGE in m.flags:
                raise NoBobbinError(f"the outline found there ({m.radius_mm:.1f} mm at {m.distance_mm:.0f} mm) shows "
                                    "no core tube and lies outside the working range")
        scale = calib.rect.focal_px / m.center_mm[2]
        width_px, height_px = 2.0 * m.radius_mm * scale, (m.package_height_mm or 0.0) * scale
        edge = options.border_px
        cut = (roi.x <= edge or roi.y <= edge or roi.x + roi.w >= image_w - edge
               or roi.y + roi.h >= image_h - edge)
        if (Flag.CORE_NOT_VISIBLE in m.flags and width_px < STUB_WIDTH_SHARE * roi.w
                and (cut or height_px < STUB_HEIGHT_SHARE * roi.h)):
            raise NoBobbinError(f"the outline ({m.radius_mm:.1f} mm, {width_px:.0f} x {height_px:.0f} px in a "
                                f"{roi.w} x {roi.h} box) is narrow and short and shows no core tube (a core stub, "
                                "a texture pair)")

    return stands


def _measure_box(roi: Roi, left: NDArray[np.uint8], right: NDArray[np.uint8], prep: Prepared,
                 options: MeasureOptions, trace: Trace | None) -> BobbinMeasurement:
    """The spindle's bobbin in patrol box ``roi``: ``measure_roi`` in the box, then in the box grown by each
    of ``ROI_RETRY_GROWS``, every reading held to the box's rules (``_box_stands``). A reading found in a grown
    box counts only where its axis lies inside the box given: a grown box holds more of the neighbours, and a
    neighbour's reading under this spindle is worse than none. It is a second guess, so a cell's reading there
    must hold as a side pair's does (both eyes agree, a clean outline), not only be a plausible bobbin. The
    reading reports the box given."""
    calib = prep.calib
    try:
        return measure_roi(roi, left, right, prep, options, trace,
                            cell_stands=_box_stands(plausible_stands, roi, calib),
                            pair_stands=_box_stands(side_pair_stands, roi, calib), reported=roi)
    except NoBobbinError as exc:
        first = exc
    height, width = left.shape[:2]
    again = _box_stands(side_pair_stands, roi, calib, inside=True)
    tried, notes = {roi}, []
    for fraction in ROI_RETRY_GROWS:
        box = roi.grown(fraction, width, height)
        if box in tried:
            continue  # clipped by the image to a box already searched
        tried.add(box)
        label = f"ROI grown by {fraction:.0%}"
        if trace is not None:
            trace.box("left", (box.x, box.y, box.w, box.h), label, "roi")
        try:
            m = measure_roi(box, left, right, prep, options, trace, cell_stands=again, pair_stands=again,
                             reported=roi)
        except NoBobbinError as exc:
            notes.append(f"{label}: {str(exc).split(': ', 1)[-1][:400]}")
            continue
        if trace is not None:
            trace.note(f"{label}: measured there, its axis inside the box given")
        return m
    if trace is not None:
        trace.notes.extend(notes)
    raise NoBobbinError(f"{first}; searched again, {'; '.join(notes)}" if notes else str(first)) from first


def _axis_pixel(m: BobbinMeasurement, calib: StereoCalibration) -> tuple[float, float]:
    """Where reading ``m``'s axis point (mid-height, left camera frame) lies in the raw left image."""
    u, v = calib.eyes()[0].project(np.array(m.center_mm, np.float64))
    return float(u), float(v)


def measure_roi(roi: Roi, left: NDArray[np.uint8], right: NDArray[np.uint8], prep: Prepared,
                options: MeasureOptions, trace: Trace | None = None,
                cell_stands: Callable[[BobbinMeasurement, MeasureOptions], None] = plausible_stands,
                pair_stands: Callable[[BobbinMeasurement, MeasureOptions], None] = side_pair_stands,
                *, reported: Roi | None) -> BobbinMeasurement:
    """The best bobbin in ``roi``: cells first, each held to ``cell_stands``, then side pairs, held to
    ``pair_stands``; ``NoBobbinError`` with every candidate's reason where none stands. The reading's ``roi`` is
    ``reported`` (the spindle's box), or with ``reported`` None the package's own box (a whole frame's window)."""
    given = reported
    # The same bobbin in the right eye lies along the same rows, shifted left by its disparity.
    right_cands = locate_bobbins(right, prep.template, roi=epipolar_band(roi, prep.calib, options.search_range_mm),
                                 min_score=0.5 * options.min_match_score)
    cands = _whole_first(locate_bobbins(left, prep.template, roi=roi), roi, left.shape, trace)
    where = ','.join(map(str, roi.as_list()))
    errors: list[str] = []
    for cand in cands[:3]:  # best score first; fall back when the best cannot be measured
        # Held to a bobbin's distance and radius, as in the whole frame: a cell of the wall beside a bobbin cut by
        # the image border solved at 142 mm with a radius of 149 mm and was reported, flagged (bench.speed frame 5).
        m = roi_candidate("cell", cand, right_cands, cands, prep, options, given, trace, errors, cell_stands)
        if m is not None:
            return m
    if not cands:
        errors.append("no closed bobbin outline")
    # Issue 10: where no closed cell can be measured (photographed backgrounds, shadows, a neighbour in the
    # box), the package is looked for as a pair of straight sides, and the right eye along its rectified rows.
    pairs = _whole_first(not_stubs(locate_pairs(left, roi=roi), cands, errors, trace), roi, left.shape, trace)
    for cand in pairs[:ROI_PAIR_TRIES]:
        band, span = rectified_band(cand.bbox, prep.calib, options.search_range_mm)
        if trace is not None:
            trace.box("right", (band.x, band.y, band.w, band.h), "search band", "band")
        right_pairs = locate_pairs(right, roi=band, distinct=False, span=span)
        m = roi_candidate("side pair", cand, right_pairs, pairs, prep, options, given, trace, errors, pair_stands)
        if m is not None:
            return m
    if not pairs:
        errors.append("no pair of straight package sides")
    raise NoBobbinError(f"no measurable bobbin in ROI {where}: {'; '.join(errors)}")


CUT_PX = 3  # an outline less than this many pixels from the image's edge, or from its box's top or bottom, is cut


def _whole_first(cands: list[Candidate], roi: Roi, shape: tuple[int, ...], trace: Trace | None) -> list[Candidate]:
    """``cands`` (best score first) with each outline that is cut, by the image border or by the box's top or
    bottom, moved after the whole ones taller than it; otherwise in their order. A spindle's box is drawn around
    its whole bobbin, and a strip of the bobbin stacked above or below it, cut off by the image or by the box,
    outlines as well as a whole package (a cut rectangle has no far side to miss) but is not the spindle's: near
    the camera (bench.conditions, 430 mm) such strips scored 1.00 in the target's box and were read as its radius
    (103.4 mm for 92.0, 69.0 for 73.9; flagged, but readings). Only behind a taller whole outline: in a tight box a
    stacked target whose core stubs are hidden is cut by the box itself, and the texture cells inside it are whole.
    The box's sides are left out: a tight box's sides always touch the package."""
    height, width = shape[:2]

    def cut(c: Candidate) -> bool:
        _, y, _, h = c.bbox
        return (near_border([c.package], (width, height), CUT_PX)
                or y < roi.y + CUT_PX or y + h > roi.y + roi.h - CUT_PX)

    tallest_whole = max((c.bbox[3] for c in cands if not cut(c)), default=0)
    behind = [cut(c) and c.bbox[3] < tallest_whole for c in cands]  # by position: candidates hold arrays
    ordered = [c for c, b in zip(cands, behind, strict=True) if not b]
    ordered += [c for c, b in zip(cands, behind, strict=True) if b]
    if trace is not None and ordered and ordered[0] is not cands[0]:
        trace.note(f"outline {','.join(map(str, cands[0].bbox))} (score {cands[0].score:.2f}) is cut by the image "
                   "border or the box: the whole outlines taller than it are tried first")
    return ordered
