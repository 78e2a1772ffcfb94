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

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, overload

import cv2
import numpy as np
from numpy.typing import NDArray

from app.core.vision import baselines, methods
from app.core.vision.camera import Eye, StereoCalibration, check_pair
from app.core.vision.core_tube import columns_on_rows, find_core_tube
from app.core.vision.edges import Silhouette
from app.core.vision.errors import InputError, MethodError, NoBobbinError, VisionError
from app.core.vision.localise import Candidate, Region, Roi, load_template, locate_bobbins
from app.core.vision.match import epipolar_band, match_right, rectified_band
from app.core.vision.shape import (
    ConeFit,
    ShapeVerdict,
    classify,
    fit_cone,
    fit_cone_with_covariance,
    yarn_volume_mm3,
)
from app.core.vision.side_pairs import locate_pairs
from app.core.vision.silhouettes import (
    LR_AGREE_SIGMA,
    Picks,
    Solved,
    consistent_sides,
    located_bias_mm,
    package_silhouette,
    solve_tangents,
)
from app.core.vision.solver import (
    CircleFit,
    cross_section_basis,
    edge_planes,
    wedge_interior,
)
from app.core.vision.straightness import SideBends, line_in_raw, profile_px
from app.core.vision.trace import Trace
from app.core.vocabulary import UNSOUND, CoreSource, Flag, Method, Shape

FloatArray = NDArray[np.float64]

METHODS = tuple(methods.METHODS)  # the names a measurement accepts: the registered methods

# How far the two eyes' core radii may differ (at least): the stubs are short (30-80 rows), so each eye's pair
# of lines carries more of the texture's and the chroma's bias than its sigma says; the tube search
# (``core_tube``) already demands one radius that puts a step on all four lines, which is what rejects a
# texture edge taken for a side (those differ by millimetres). Foreign sample, tight box: the eyes of the
# cores found within 0.4 mm of the truth differed by 0.04-0.56 mm.
CORE_AGREE_MM = 0.6
MAX_RIGHT_TRIES = 3


@dataclass(frozen=True)
class MeasureOptions:
    """Settings of one measurement; the defaults are the paper's recommendations where it makes them."""

    method: str = Method.GEOMETRIC
    core_radius_mm: float | None = None  # used where the core tube does not show
    working_range_mm: tuple[float, float] = (540.0, 671.0)  # paper Sec. 4.3.1
    border_px: int = 20  # paper Sec. 4.3.2: contours closer than this to the border lose accuracy
    min_match_score: float = 0.8
    search_range_mm: tuple[float, float] = (250.0, 1500.0)  # distances at which anything counts as a bobbin
    plausible_radius_mm: tuple[float, float] = (8.0, 200.0)
    reference_distance_mm: float = 600.0  # the monocular method's fixed scale distance
    template: FloatArray | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; expected one of {', '.join(METHODS)}")
        if self.core_radius_mm is not None and self.core_radius_mm <= 0:
            raise InputError(f"core radius must be positive; got {self.core_radius_mm} mm")
        lo, hi = self.working_range_mm
        if not 0 < lo < hi:
            raise InputError(f"working range must be 0 < min < max; got {lo}-{hi} mm")


@dataclass(frozen=True)
class BobbinMeasurement:
    radius_mm: float
    core_radius_mm: float | None
    core_source: str | None  # a CoreSource, or None
    margin_mm: float | None
    distance_mm: float
    center_mm: tuple[float, float, float]  # a point on the axis at the package's mid-height, left camera frame
    uncertainty_mm: float  # one sigma of radius_mm
    roi: tuple[int, int, int, int]
    match_score: float
    flags: list[str] = field(default_factory=list)
    # Shape (issue 6): cylinder, cone or unknown, and the fit residual that decided it. For a cone,
    # radius_mm is the radius at the visible package's mid-height and center_mm the axis point there.
    shape: str = Shape.CYLINDER
    shape_residual: float = 0.0
    shape_reason: str = ""
    half_angle_deg: float | None = None  # cones: > 0 when the package widens downwards in the image
    radius_profile_mm: dict[str, float] | None = None  # top, middle, bottom, large_end (visible package)
    package_height_mm: float | None = None  # visible package length along the axis
    yarn_volume_cm3: float | None = None  # between package surface and core, over package_height_mm

    def to_dict(self) -> dict[str, Any]:
        return {
            "radius_mm": round(self.radius_mm, 4),
            "core_radius_mm": None if self.core_radius_mm is None else round(self.core_radius_mm, 4),
            "core_source": self.core_source,
            "margin_mm": None if self.margin_mm is None else round(self.margin_mm, 4),
            "distance_mm": round(self.distance_mm, 2),
            "center_mm": [round(v, 3) for v in self.center_mm],
            "uncertainty_mm": round(self.uncertainty_mm, 4),
            "roi": list(self.roi),
            "match_score": round(self.match_score, 4),
            "flags": list(self.flags),
            "shape": self.shape,
            "shape_residual": round(self.shape_residual, 6),
            "shape_reason": self.shape_reason,
            "half_angle_deg": None if self.half_angle_deg is None else round(self.half_angle_deg, 4),
            "radius_profile_mm": None if self.radius_profile_mm is None
            else {k: round(v, 4) for k, v in self.radius_profile_mm.items()},
            "package_height_mm": None if self.package_height_mm is None else round(self.package_height_mm, 2),
            "yarn_volume_cm3": None if self.yarn_volume_cm3 is None else round(self.yarn_volume_cm3, 2),
        }


@dataclass(frozen=True)
class MeasureResult:
    bobbins: list[BobbinMeasurement]
    method: str
    elapsed_ms: float
    # Whole frame, a baseline method: bobbins found (their geometric reading stands) that the method could
    # not measure, as (raw left box X, Y, W, H; why). Never silently dropped (issue 14).
    unmeasured: list[tuple[tuple[int, int, int, int], str]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"bobbins": [b.to_dict() for b in self.bobbins], "method": self.method,
                "elapsed_ms": round(self.elapsed_ms, 2),
                "unmeasured": [{"roi": list(box), "reason": reason} for box, reason in self.unmeasured]}


# --------------------------------------------------------------------------------------------------



def _axis_columns(fit: CircleFit, calib: StereoCalibration, eye: Eye, rows: NDArray[np.int64]) -> FloatArray:
    """Raw-image column of the solved axis on each raw row of ``eye``."""
    rect = calib.rect
    point, direction = rect.R1.T @ fit.axis_point_mm, rect.R1.T @ fit.axis_dir  # left camera frame
    # Points along the axis within the field of view only: the distortion polynomial folds back on
    # itself far outside the image and would give nonsense columns.
    t = np.linspace(-0.45, 0.45, 181) * float(point[2])
    pts = point[None, :] + t[:, None] * direction[None, :]
    return columns_on_rows(pts, eye, rows)


def _near_border(regions: list[Region | None], size: tuple[int, int], margin: int) -> bool:
    w, h = size
    for r in regions:
        if r is None:
            continue
        x, y, rw, rh = r.bbox
        if x < margin or y < margin or x + rw > w - margin or y + rh > h - margin:
            return True
    return False


def _trace_package(trace: Trace, calib: StereoCalibration, sil_l: Silhouette, sil_r: Silhouette, other: Candidate,
                   fit: CircleFit) -> None:
    """Record both eyes' edge points, fitted sides (drawn back in raw coordinates) and the solved axis."""
    trace.box("right", other.bbox, f"matched {other.score:.2f}", "candidate")
    for eye, sil in zip(calib.eyes(), (sil_l, sil_r), strict=True):
        for (x, y), line, name in zip(sil.raw_points, (sil.left, sil.right), ("left", "right"), strict=False):
            trace.edge_points(eye.name, x, y)
            rows = np.arange(int(y.min()), int(y.max()) + 1, dtype=np.int64)
            completed = ", completed from the other three" if line.completed else ""
            trace.line(eye.name, line_in_raw(line, rows, eye), rows.astype(float),
                       f"{name} side: {line.n_points} rows, rms {line.residual_px:.2f} px{completed}", "side")
            if line.completed:
                trace.note(f"{eye.name} eye: the {name} side located where the other three sides put it (the side "
                           "found first lies on another object's edge beyond the package)")
        y0, y1 = (int(v) for v in (min(float(y.min()) for _, y in sil.raw_points),
                                   max(float(y.max()) for _, y in sil.raw_points)))
        rows = np.arange(max(y0 - 60, 0), y1 + 60, dtype=np.int64)
        trace.line(eye.name, _axis_columns(fit, calib, eye, rows), rows.astype(float), "axis", "axis")


SIDE_BIAS_SHARE = 0.5  # of the eyes' disagreement beyond its noise, the share that reaches the fused radius


def side_bias_mm(diff_mm: float, sigma_lr_mm: float) -> float:
    """The radius's one-sigma error from side biases that the propagated sigma does not hold (mm).

    The four tangent lines over-determine the circle (paper Sec. 3: three unknowns), so each eye's pair gives
    its own radius. Noise alone makes them differ by about ``sigma_lr_mm``; a side located off the silhouette
    (a shadow along it, a blurred limb, a texture line) makes them differ by more, and moves the fused radius
    too. With each side's bias independent and alike, the difference of the eyes' radii has twice the variance
    of one eye's, and the fused radius (both eyes) half of it: the fused radius's share of the excess
    difference is one half (``SIDE_BIAS_SHARE``). It is one sample of the biases, so it says something only
    where it stands out of the noise: sqrt(max(diff^2 - sigma_lr^2, 0)). On the foreign sample (tight box) it
    is below 0.03 mm for every reading but the two whose sides are off (c004: 0.19 mm of excess for a 0.36 mm
    error; c015: 0.06 mm for 0.35 mm, both eyes' sides out alike, which no disagreement shows)."""
    return SIDE_BIAS_SHARE * math.sqrt(max(diff_mm**2 - sigma_lr_mm**2, 0.0))


def _measure_one(cand: Candidate, right_cands: list[Candidate], gray_l: Planes,
                 gray_r: Planes, calib: StereoCalibration, options: MeasureOptions,
                 roi: Roi | None, sgbm: baselines.SgbmDepth | None, trace: Trace | None = None,
                 stands: Callable[[BobbinMeasurement, MeasureOptions], None] | None = None) -> BobbinMeasurement:
    """One candidate measured. ``stands`` (the caller holds the final reading to it too): where the radius is
    the solver's, it is also asked before the core tube search, which none of its tests needs, so that a
    candidate that cannot stand is spared that search (a patrol box tries up to ``ROI_PAIR_TRIES``)."""
    rect = calib.rect
    matches = match_right(cand, right_cands, calib, options.search_range_mm)
    if not matches:
        raise NoBobbinError(f"right eye: none of {len(right_cands)} outlines lies on the same rectified rows with "
                            "a disparity in the search range and a similar width")
    eye_l, eye_r = calib.eyes()
    sil_l = package_silhouette(gray_l, [cand.package], eye_l, outline_px=cand.outline_px)
    if sil_l is None:
        raise NoBobbinError("left eye: too few rows of clean silhouette edge to fit the package sides")
    chosen = methods.method(options.method)
    solver = chosen.solver
    # The best-ranked right candidate normally is the bobbin; where neighbours look alike, the one whose
    # tangents agree with the left eye's is.
    tried: list[tuple[float, Candidate, Silhouette, Silhouette, Solved, Picks, SideBends]] = []
    for other in matches[:MAX_RIGHT_TRIES]:
        sil_r = package_silhouette(gray_r, [other.package], eye_r, outline_px=other.outline_px)
        if sil_r is None:
            continue
        bends = SideBends(calib, (cand.package, other.package), (gray_l, gray_r), (sil_l, sil_r))
        best = consistent_sides(calib, sil_l, sil_r, solver, bends)
        if best is None:
            continue
        tried.append((best[0], other, *best[1:], bends))
        if best[0] < LR_AGREE_SIGMA:
            break
    if not tried:
        raise NoBobbinError("right eye: too few rows of clean silhouette edge in any of "
                            f"{len(matches[:MAX_RIGHT_TRIES])} matched outlines")
    _, other, sil_l, sil_r, pkg, picks, bends = min(tried, key=lambda item: item[0])
    if trace is not None:
        _trace_package(trace, calib, sil_l, sil_r, other, pkg.fit)
    flags: list[str] = []
    shape = _shape(calib, sil_l, sil_r, pkg, cand.package, bends.worst(picks))
    # A cone's silhouette planes do not share the cylinder fit's axis; the core tube shares the cone's.
    axis_fit = pkg.fit if shape.verdict.shape == Shape.CYLINDER else replace(
        pkg.fit, axis_point_mm=shape.cone.axis_point_mm, axis_dir=shape.cone.axis_dir)

    radius, sigma = pkg.fit.radius_mm, pkg.sigma_mm
    diff = pkg.fit.radius_left_mm - pkg.fit.radius_right_mm  # the two eyes' radii
    if shape.verdict.shape != Shape.CYLINDER:
        radius, sigma = shape.cone.radius_mm, shape.sigma_radius_mm
        diff = shape.cone.radius_left_mm - shape.cone.radius_right_mm
    # Two estimates of the sides' systematic offsets: the one each side's own evidence predicts, and the one
    # the eyes' disagreement shows. They estimate one thing, so the larger counts, not both.
    located = located_bias_mm(calib, sil_l, sil_r, solver)
    sigma = math.hypot(sigma, max(located, side_bias_mm(diff, pkg.sigma_lr_mm)))

    # Geometry of the axis, in the left camera frame (rectified frame rotated back by R1^T).
    a_rect, p_rect = axis_fit.axis_dir, axis_fit.axis_point_mm  # a cone's: at the visible mid-height
    centre = rect.R1.T @ p_rect
    distance = float(np.linalg.norm(p_rect - (p_rect @ a_rect) * a_rect))
    lo, hi = options.working_range_mm
    if not lo <= distance <= hi:
        flags.append(Flag.OUTSIDE_WORKING_RANGE)
    if cand.score < options.min_match_score:
        flags.append(Flag.LOW_MATCH_SCORE)
    if shape.verdict.shape == Shape.UNKNOWN:
        flags.append(Flag.SHAPE_INCONSISTENT)
    if abs(diff) > max(LR_AGREE_SIGMA * pkg.sigma_lr_mm, 0.3):
        flags.append(Flag.LEFT_RIGHT_DISAGREE)
    x, y, w, h = roi.as_list() if roi is not None else cand.package.bbox

    def reading(radius: float, sigma: float, core_radius: float | None, core_source: str | None
                ) -> BobbinMeasurement:
        margin = None if core_radius is None else radius - core_radius
        return BobbinMeasurement(
            radius_mm=float(radius), core_radius_mm=core_radius, core_source=core_source, margin_mm=margin,
            distance_mm=distance, center_mm=(float(centre[0]), float(centre[1]), float(centre[2])),
            uncertainty_mm=sigma, roi=(x, y, w, h), match_score=cand.score, flags=sorted(flags),
            **shape.fields(radius, core_radius),
        )

    if stands is not None and not chosen.own_radius:
        stands(reading(radius, sigma, None, None), options)  # raises where it cannot stand

    # The core tube shares the package's axis; both stubs together give the longest lines.
    core_radius, core_source = None, None
    # (``core_tube``: one radius about the axis that puts a step on all four of the tube's lines.)
    tube = find_core_tube((gray_l, gray_r), (cand.package.bbox, other.package.bbox), calib,
                          rect.R1.T @ axis_fit.axis_point_mm, rect.R1.T @ axis_fit.axis_dir, pkg.fit.radius_mm)
    c_l, c_r = tube.silhouettes if tube.silhouettes is not None else (None, None)
    if trace is not None:
        trace.note(f"core tube: {tube.reason}")
        for eye, core_sil in (("left", c_l), ("right", c_r)):
            for px, py in (core_sil.raw_points if core_sil is not None else ()):
                trace.edge_points(eye, px, py, kind="core")
    if c_l is not None and c_r is not None:
        try:
            core = solve_tangents(calib, c_l, c_r, "bisector", axis=axis_fit.axis_dir)
            # Both eyes' tangent pairs must give the same tube, as for the package: a texture edge taken
            # for a stub's side gives each eye another radius (issue 10).
            core_agrees = abs(core.fit.radius_left_mm - core.fit.radius_right_mm) <= max(4.0 * core.sigma_lr_mm,
                                                                                     CORE_AGREE_MM)
            if 0 < core.fit.radius_mm < pkg.fit.radius_mm and core_agrees:
                core_radius, core_source = core.fit.radius_mm, CoreSource.MEASURED
        except VisionError:
            pass
    if core_radius is None:
        flags.append(Flag.CORE_NOT_VISIBLE)
        if options.core_radius_mm is not None:
            core_radius, core_source = options.core_radius_mm, CoreSource.GIVEN

    # The method's radius and sigma: the solver's for the geometric methods, a baseline's own (``methods``).
    radius, sigma = chosen.radius(methods.Measured(
        radius, sigma, sil_l, c_l if core_source == CoreSource.MEASURED else None, core_radius, rect.focal_px,
        rect.baseline_mm, options.reference_distance_mm, options.working_range_mm, sgbm))
    size = (gray_l[0].shape[1], gray_l[0].shape[0])
    core_spans = [c.raw_x_span for c in (c_l, c_r) if c is not None and core_source == CoreSource.MEASURED]
    if _near_border([cand.package, other.package], size, options.border_px) or any(
            left < options.border_px or right > size[0] - options.border_px for left, right in core_spans):
        flags.append(Flag.NEAR_IMAGE_BORDER)
    return reading(radius, sigma, core_radius, core_source)


@dataclass(frozen=True)
class _ShapeResult:
    verdict: ShapeVerdict
    cone: ConeFit  # moved to the visible package's mid-height
    sigma_radius_mm: float
    s_top_mm: float  # axial ends of the visible package, relative to mid-height (top < 0 < bottom)
    s_bottom_mm: float

    def fields(self, radius_mm: float, core_radius_mm: float | None) -> dict[str, Any]:
        """The BobbinMeasurement fields of the shape."""
        height = self.s_bottom_mm - self.s_top_mm
        if self.verdict.shape == Shape.CYLINDER:
            r_top = r_bottom = radius_mm
            profile = None
        else:
            r_top, r_bottom = float(self.cone.radius_at(self.s_top_mm)), float(self.cone.radius_at(self.s_bottom_mm))
            profile = {"top": r_top, "middle": self.cone.radius_mm, "bottom": r_bottom,
                       "large_end": max(r_top, r_bottom)}
        volume = None
        if core_radius_mm is not None and self.verdict.shape != Shape.UNKNOWN:
            volume = yarn_volume_mm3(r_top, r_bottom, height, core_radius_mm) / 1000.0
        return {"shape": self.verdict.shape, "shape_residual": self.verdict.residual,
                "shape_reason": self.verdict.reason,
                "half_angle_deg": self.cone.half_angle_deg if self.verdict.shape == Shape.CONE else None,
                "radius_profile_mm": profile, "package_height_mm": height, "yarn_volume_cm3": volume}


def _shape(calib: StereoCalibration, sil_l: Silhouette, sil_r: Silhouette, pkg: Solved, package: Region,
           bend: float) -> _ShapeResult:
    """Cylinder, cone or neither, from the four silhouette planes and the straightness of the outline
    (``bend``: the worst side's, ``SideBends``)."""
    rect = calib.rect
    edges = [sil_l.left, sil_l.right, sil_r.left, sil_r.right]
    ref_y = 0.5 * (sil_l.left.y_ref + sil_l.right.y_ref)
    first = fit_cone(edge_planes(rect.P1, rect.P2, edges), wedge_interior(rect.P1, rect.P2, edges, ref_y),
                     pkg.fit.axis_point_mm)
    s_top, s_bottom = _axial_extent(first, package, calib)
    mid = 0.5 * (s_top + s_bottom)
    # Again with the reference at mid-height, so that the propagated sigma is that of the radius there.
    cone, cov = fit_cone_with_covariance(rect.P1, rect.P2, edges, ref_y, first.moved_to(mid).axis_point_mm)
    verdict = classify(cone, math.sqrt(max(cov[0, 0], 0.0)), profile_px(package), bend)
    return _ShapeResult(verdict, cone, math.sqrt(max(cov[1, 1], 0.0)), s_top - mid, s_bottom - mid)


def _axial_extent(cone: ConeFit, package: Region, calib: StereoCalibration) -> tuple[float, float]:
    """Axial positions (relative to the cone's reference) of the package's top and bottom ends, from the
    first and last rows of its outline in the left eye: the s at which the end's rim circle (radius
    r(s)) reaches that row, found by bisection (the rim's extreme row grows with s)."""
    rect = calib.rect
    x, y, w, h = package.bbox
    _, ry = calib.eye("left").rectify(np.array([x + w / 2, x + w / 2], float), np.array([y, y + h - 1], float))
    e1, e2 = cross_section_basis(cone.axis_dir)
    theta = np.linspace(0, 2 * np.pi, 96, endpoint=False)
    ring = np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2  # (96, 3)

    def rim_rows(s: float) -> FloatArray:
        pts = cone.axis_point_mm + s * cone.axis_dir + max(float(cone.radius_at(s)), 0.0) * ring
        hom = np.column_stack([pts, np.ones(len(pts))]) @ rect.P1.T
        return np.asarray(hom[:, 1] / hom[:, 2], np.float64)

    def solve(row: float, pick: Callable[[FloatArray], float]) -> float:
        lo, hi = -600.0, 600.0
        for _ in range(40):
            midpoint = 0.5 * (lo + hi)
            if pick(rim_rows(midpoint)) < row:
                lo = midpoint
            else:
                hi = midpoint
        return 0.5 * (lo + hi)

    return solve(float(ry[0]), lambda r: float(r.min())), solve(float(ry[1]), lambda r: float(r.max()))


CONTINUE_GAP_PX = 12  # stacked bobbins on a creel are 40 mm and more apart (~100 px); parts of one package touch


def _continued(m: BobbinMeasurement, cand: Candidate, cands: list[Candidate]) -> BobbinMeasurement:
    """``m`` as shape ``unknown`` (flagged ``shape_inconsistent``) when its outline continues, without a
    gap, into another outline of similar width on the same axis: one package in two parts (a step where
    layers sloughed or collapsed, two packages merged). Each part alone is a straight-sided cylinder, so
    only this neighbourhood tells; a radius of one part is not the package's."""
    x, y, w, h = cand.bbox
    for other in cands:
        if other is cand:
            continue
        ox, oy, ow, oh = other.bbox
        overlap = min(x + w, ox + ow) - max(x, ox)
        gap = max(oy - (y + h), y - (oy + oh))
        if -gap > 0.3 * min(h, oh):
            continue  # mostly the same rows: another outline of this part (a nested side pair), not a next part
        # An end face seen at an angle is a flat ellipse of the package's width: too short, and no
        # package outline (low template score), so it does not count as a second part.
        if (overlap >= 0.6 * min(w, ow) and 0.6 <= ow / w <= 1.67 and gap < CONTINUE_GAP_PX
                and oh >= 0.4 * h and other.score >= 0.6):
            reason = (f"the outline continues {'below' if oy > y else 'above'} into another of similar width "
                      "(a step, or two packages merged)")
            return replace(m, shape=Shape.UNKNOWN, shape_residual=float(max(gap, 0)), shape_reason=reason,
                           half_angle_deg=None, radius_profile_mm=None, yarn_volume_cm3=None,
                           flags=sorted({*m.flags, Flag.SHAPE_INCONSISTENT}))
    return m


# Side pairs measured at most in one ROI before it is reported as not measurable. In a patrol box that also
# holds parts of neighbours, the pairs that span a neighbour's side, a post or the wall rank above the target
# (their score grows with their size), and each fails only at the geometry (the eyes disagree, an implausible
# distance). On the foreign sample's boxes grown by 15-50 % the target stood at tries 7-18; with 6 tries the
# box was reported unmeasurable (docs/benchmarks.md, "ROI budget"). The price is time where nothing stands:
# 20 tries of 0.35-1.5 s each on this 2-core machine (issue 11).
ROI_PAIR_TRIES = 20


def _plausible(m: BobbinMeasurement, options: MeasureOptions) -> bool:
    lo, hi = options.search_range_mm
    r_lo, r_hi = options.plausible_radius_mm
    return lo <= m.distance_mm <= hi and r_lo <= m.radius_mm <= r_hi


def to_gray_float(image: NDArray[np.uint8]) -> NDArray[np.float32]:
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    return gray.astype(np.float32)


class Planes(Sequence[NDArray[np.float32]]):
    """Grey first, then the colour planes, as float32, each converted only when first asked for: the
    silhouette search looks at colour only where grey shows no clear step."""

    def __init__(self, image: NDArray[np.uint8]) -> None:
        self._image = image
        self._cache: dict[int, NDArray[np.float32]] = {}

    def __len__(self) -> int:
        return 4 if self._image.ndim == 3 else 1

    @overload
    def __getitem__(self, k: int) -> NDArray[np.float32]: ...
    @overload
    def __getitem__(self, k: slice) -> Sequence[NDArray[np.float32]]: ...

    def __getitem__(self, k: int | slice) -> NDArray[np.float32] | Sequence[NDArray[np.float32]]:
        if isinstance(k, slice):
            return [self[i] for i in range(len(self))[k]]
        if not 0 <= k < len(self):
            raise IndexError(k)
        if k not in self._cache:
            self._cache[k] = to_gray_float(self._image) if k == 0 else self._image[:, :, k - 1].astype(np.float32)
        return self._cache[k]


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
    prep = _prepare(left, right, calib, options)
    right_cands = locate_bobbins(right, prep.template, min_score=0.5 * options.min_match_score)
    cands = locate_bobbins(left, prep.template, min_score=options.min_match_score)
    reasons: list[str] = []
    results = []
    unmeasured: list[tuple[tuple[int, int, int, int], str]] = []

    def attempt(what: str, cand: Candidate, right_cands: list[Candidate], cands: list[Candidate],
                stands: Callable[[BobbinMeasurement, MeasureOptions], None]) -> None:
        try:
            m = _try_candidate(what, cand, right_cands, cands, prep, options, None, trace, reasons, stands)
        except MethodError as exc:
            # The baseline failed; is there a bobbin there at all? Its geometric reading says so or not.
            found = _try_candidate(what, cand, right_cands, cands, prep, replace(options, method=Method.GEOMETRIC),
                                   None, None, [], stands)
            if found is not None:
                unmeasured.append((found.roi, f"{options.method}: {exc}"))
            return
        if m is not None:
            results.append(m)

    for cand in cands:
        attempt("cell", cand, right_cands, cands, _plausible_stands)
    if not results:
        # Issue 10: no cell gave a bobbin; look for packages as pairs of straight sides. Such a candidate is
        # weaker evidence than a closed cell, so its reading is held to ``_side_pair_stands``.
        pairs = _not_stubs(locate_pairs(left, min_score=WHOLE_FRAME_PAIR_SCORE), cands, reasons, trace)
        pairs = pairs[:WHOLE_FRAME_PAIRS]
        for cand in pairs:
            band, span = rectified_band(cand.bbox, prep.calib, options.search_range_mm)
            right_pairs = locate_pairs(right, roi=band, distinct=False, span=span)
            attempt("side pair", cand, right_pairs, pairs, _side_pair_stands)
    results = _dedupe(results)
    if not unmeasured and all(UNSOUND & set(m.flags) for m in results):
        # Nothing found, or only readings whose geometry does not hold together (often not the bobbin at
        # all: a core stub between stacked packages, a pair spanning two objects): search the frame in
        # windows. A window's reading of an axis already reported does not replace that reading.
        results = _dedupe(_window_search(left, right, prep, options, trace, reasons), keep=results)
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
        trace.notes.extend(_outcome_note(m) for m in results)
    return MeasureResult(results, options.method, (time.perf_counter() - t0) * 1000.0, unmeasured)


WINDOW_PX = 800  # a window of the whole-frame search: holds the widest package of the working range (120 mm at
# 540 mm is ~670 px at the rig's 1500 px focal length), and a few neighbours' parts, as a patrol box grown by 50 %
# does; windows overlap by half, so that a package up to 400 px wide lies wholly inside one


def frame_windows(width: int, height: int) -> list[Roi]:
    """Full-height windows across a (width x height) image, ``WINDOW_PX`` wide, overlapping by half."""
    if width <= WINDOW_PX:
        return [Roi(0, 0, width, height)]
    step = WINDOW_PX // 2
    xs = [*range(0, width - WINDOW_PX, step), width - WINDOW_PX]
    return [Roi(x, 0, WINDOW_PX, height) for x in xs]


def _window_search(left: NDArray[np.uint8], right: NDArray[np.uint8], prep: _Prepared, options: MeasureOptions,
                   trace: Trace | None, reasons: list[str]) -> list[BobbinMeasurement]:
    """The whole frame as a row of patrol boxes (``frame_windows``), each searched as an ROI is.

    Issue 10: in a whole frame a side runs on past its package along collinear wall and shadow edges, so the
    true pair scores low against the frame's other pairs (c008's 0.36 whole, 0.87 in its box) and the whole
    frame's score bar drops it; inside a box it ranks by its size among fewer competitors and is tried on the
    box's budget. A box is a hint a patrol plan gives; here none was given, so every reading must hold as a
    side pair's does and show its core tube (``_window_stands``), a closed cell's included. It
    costs seconds a frame (each window may try ``ROI_PAIR_TRIES`` pairs), so it runs only where the frame's own
    search found nothing sound; the patrol worker always measures in boxes and never gets here."""
    found: list[BobbinMeasurement] = []
    for roi in frame_windows(left.shape[1], left.shape[0]):
        if trace is not None:
            trace.box("left", (roi.x, roi.y, roi.w, roi.h), "window", "roi")
        try:
            found.append(_measure_roi(roi, left, right, prep, options, trace, cell_stands=_window_stands,
                                      pair_stands=_window_stands, reported=None))
        except MethodError:
            continue  # no baseline reading in that window; the geometric search above already reported none
        except NoBobbinError as exc:
            reasons.append(f"window {','.join(map(str, roi.as_list()))}: {str(exc)[:200]}")
    return found


def _plausible_stands(m: BobbinMeasurement, options: MeasureOptions) -> None:
    """Raise ``NoBobbinError`` unless the reading is at a bobbin's distance with a bobbin's radius."""
    if not _plausible(m, options):
        raise NoBobbinError(f"outline at {m.distance_mm:.0f} mm with radius {m.radius_mm:.1f} mm is not a bobbin")


def _side_pair_stands(m: BobbinMeasurement, options: MeasureOptions) -> None:
    """Raise ``NoBobbinError`` unless a reading from a side pair can stand: a plausible bobbin, both eyes
    agree on its radius and its outline is a clean cylinder or cone. A side pair is weaker evidence than a
    closed cell; where the geometry does not hold together it is far more often the wrong outline (a
    neighbour's side, a shadow edge, the core) than a damaged package, and no reading is better than a
    wrong one."""
    _plausible_stands(m, options)
    if Flag.LEFT_RIGHT_DISAGREE in m.flags:
        raise NoBobbinError(f"the two eyes' tangent pairs disagree on the radius (solved {m.radius_mm:.2f} mm, "
                            "left_right_disagree)")
    if m.shape == Shape.UNKNOWN:
        raise NoBobbinError(f"the outline is not a clean package ({m.shape_reason})")


def _window_stands(m: BobbinMeasurement, options: MeasureOptions) -> None:
    """A window's reading (``_window_search``) stands as a side pair's does and where its core tube was
    measured: the core stubs on the package's axis are the paper's bobbin signature, and without a patrol box
    a pair of straight sides alone can be anything (on the foreign sample, c003's moon-textured wall gave a
    13.4 mm "package" at 817 mm whose eyes agreed and whose sides were straight). ``_measure_one`` asks before
    the core tube is looked for, when no reading carries ``core_not_visible`` yet; the final reading is asked
    again."""
    _side_pair_stands(m, options)
    if Flag.CORE_NOT_VISIBLE in m.flags:
        raise NoBobbinError("no core tube on the package's axis (a window's find must show one)")


WHOLE_FRAME_PAIRS = 12  # side pairs measured at most in a whole frame, best score first
WHOLE_FRAME_PAIR_SCORE = 0.45  # ... and at least this score (a clean package without a visible core: 0.7)


def measure_rois(left: NDArray[np.uint8], right: NDArray[np.uint8], calib: StereoCalibration, rois: list[Roi],
                 options: MeasureOptions | None = None, traces: list[Trace] | None = None
                 ) -> list[BobbinMeasurement | VisionError]:
    """One outcome per ROI, in order: the measurement, or the ``VisionError`` saying why that spindle could
    not be measured. An empty creel position does not cost the other spindles of the frame their readings.
    A bad pair (sizes, calibration) or an ROI outside the image still raises for the whole frame.
    With ``traces``, one ``Trace`` per ROI is appended to it (``app.core.vision.draw`` makes the picture)."""
    options = options or MeasureOptions()
    prep = _prepare(left, right, calib, options)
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
            trace.note(_outcome_note(outcome))
        outcomes.append(outcome)
    return outcomes


def _outcome_note(outcome: BobbinMeasurement | VisionError) -> str:
    if isinstance(outcome, VisionError):
        return f"FAILED: {outcome}"
    core = ("core not measured" if outcome.core_source != CoreSource.MEASURED
            else f"core {outcome.core_radius_mm:.2f} mm")
    return (f"radius {outcome.radius_mm:.3f} +- {outcome.uncertainty_mm:.3f} mm, {core}, distance "
            f"{outcome.distance_mm:.1f} mm, shape {outcome.shape}, flags: {', '.join(outcome.flags) or 'none'}")


@dataclass(frozen=True)
class _Prepared:
    calib: StereoCalibration
    template: FloatArray
    gray_l: Planes
    gray_r: Planes
    sgbm: baselines.SgbmDepth | None


def _prepare(left: NDArray[np.uint8], right: NDArray[np.uint8], calib: StereoCalibration,
             options: MeasureOptions) -> _Prepared:
    check_pair(left, right, calib)
    if calib.image_size is None:
        calib = calib.with_image_size((left.shape[1], left.shape[0]))
    calib = calib.rectified()
    template = options.template if options.template is not None else load_template()
    sgbm = baselines.SgbmDepth.compute(left, right, calib) if methods.method(options.method).needs_depth else None
    return _Prepared(calib, template, Planes(left), Planes(right), sgbm)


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


def _measure_box(roi: Roi, left: NDArray[np.uint8], right: NDArray[np.uint8], prep: _Prepared,
                 options: MeasureOptions, trace: Trace | None) -> BobbinMeasurement:
    """The spindle's bobbin in patrol box ``roi``: ``_measure_roi`` in the box, then in the box grown by each
    of ``ROI_RETRY_GROWS``, every reading held to the box's rules (``_box_stands``). A reading found in a grown
    box counts only where its axis lies inside the box given: a grown box holds more of the neighbours, and a
    neighbour's reading under this spindle is worse than none. It is a second guess, so a cell's reading there
    must hold as a side pair's does (both eyes agree, a clean outline), not only be a plausible bobbin. The
    reading reports the box given."""
    calib = prep.calib
    try:
        return _measure_roi(roi, left, right, prep, options, trace,
                            cell_stands=_box_stands(_plausible_stands, roi, calib),
                            pair_stands=_box_stands(_side_pair_stands, roi, calib), reported=roi)
    except NoBobbinError as exc:
        first = exc
    height, width = left.shape[:2]
    again = _box_stands(_side_pair_stands, roi, calib, inside=True)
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
            m = _measure_roi(box, left, right, prep, options, trace, cell_stands=again, pair_stands=again,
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


def _measure_roi(roi: Roi, left: NDArray[np.uint8], right: NDArray[np.uint8], prep: _Prepared,
                 options: MeasureOptions, trace: Trace | None = None,
                 cell_stands: Callable[[BobbinMeasurement, MeasureOptions], None] = _plausible_stands,
                 pair_stands: Callable[[BobbinMeasurement, MeasureOptions], None] = _side_pair_stands,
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
        m = _roi_candidate("cell", cand, right_cands, cands, prep, options, given, trace, errors, cell_stands)
        if m is not None:
            return m
    if not cands:
        errors.append("no closed bobbin outline")
    # Issue 10: where no closed cell can be measured (photographed backgrounds, shadows, a neighbour in the
    # box), the package is looked for as a pair of straight sides, and the right eye along its rectified rows.
    pairs = _whole_first(_not_stubs(locate_pairs(left, roi=roi), cands, errors, trace), roi, left.shape, trace)
    for cand in pairs[:ROI_PAIR_TRIES]:
        band, span = rectified_band(cand.bbox, prep.calib, options.search_range_mm)
        if trace is not None:
            trace.box("right", (band.x, band.y, band.w, band.h), "search band", "band")
        right_pairs = locate_pairs(right, roi=band, distinct=False, span=span)
        m = _roi_candidate("side pair", cand, right_pairs, pairs, prep, options, given, trace, errors, pair_stands)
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
        return (_near_border([c.package], (width, height), CUT_PX)
                or y < roi.y + CUT_PX or y + h > roi.y + roi.h - CUT_PX)

    tallest_whole = max((c.bbox[3] for c in cands if not cut(c)), default=0)
    behind = [cut(c) and c.bbox[3] < tallest_whole for c in cands]  # by position: candidates hold arrays
    ordered = [c for c, b in zip(cands, behind, strict=True) if not b]
    ordered += [c for c, b in zip(cands, behind, strict=True) if b]
    if trace is not None and ordered and ordered[0] is not cands[0]:
        trace.note(f"outline {','.join(map(str, cands[0].bbox))} (score {cands[0].score:.2f}) is cut by the image "
                   "border or the box: the whole outlines taller than it are tried first")
    return ordered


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


def _not_stubs(pairs: list[Candidate], cells: list[Candidate], errors: list[str], trace: Trace | None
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


def _roi_candidate(what: str, cand: Candidate, right_cands: list[Candidate], cands: list[Candidate],
                   prep: _Prepared, options: MeasureOptions, roi: Roi | None, trace: Trace | None, errors: list[str],
                   stands: Callable[[BobbinMeasurement, MeasureOptions], None] | None = None
                   ) -> BobbinMeasurement | None:
    """``_try_candidate`` in an ROI, where a baseline method's failure is one more reason in the ROI's error."""
    try:
        return _try_candidate(what, cand, right_cands, cands, prep, options, roi, trace, errors, stands)
    except MethodError as exc:
        errors.append(f"{what} {','.join(map(str, cand.bbox))} (score {cand.score:.2f}): {exc}")
        return None


def _try_candidate(what: str, cand: Candidate, right_cands: list[Candidate], cands: list[Candidate],
                   prep: _Prepared, options: MeasureOptions, roi: Roi | None, trace: Trace | None, errors: list[str],
                   stands: Callable[[BobbinMeasurement, MeasureOptions], None] | None = None
                   ) -> BobbinMeasurement | None:
    """One candidate of an ROI (or, ``roi`` None, of the whole frame) measured and held to ``stands``, or
    None with the reason appended to ``errors`` and the candidate marked rejected in ``trace``."""
    label = f"{what} {cand.score:.2f}"
    try:
        m = _continued(_measure_one(cand, right_cands, prep.gray_l, prep.gray_r, prep.calib, options, roi,
                                    prep.sgbm, trace, stands), cand, cands)
        if stands is not None:
            stands(m, options)  # after _continued: an outline that continues into another part is not clean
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


def _dedupe(results: list[BobbinMeasurement], keep: Sequence[BobbinMeasurement] = ()) -> list[BobbinMeasurement]:
    """Two cells of one bobbin (a split package) give the same axis: keep the better-scoring one. ``keep``:
    readings kept already, whose axes ``results`` may only add to."""
    kept: list[BobbinMeasurement] = list(keep)
    for m in sorted(results, key=lambda m: -m.match_score):
        c = np.array(m.center_mm)
        if all(np.linalg.norm(c - np.array(k.center_mm)) > 0.5 * k.radius_mm for k in kept):
            kept.append(m)
    return kept
