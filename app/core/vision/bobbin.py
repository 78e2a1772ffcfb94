"""One candidate outline measured into a reading (the single-candidate pipeline).

left candidate -> its match among the right eye's candidates (``match``)
               -> sub-pixel silhouette lines in both eyes (``silhouettes``, ``edges``), the sides' alternatives
                  where the eyes disagree (``silhouettes.consistent_sides``)
               -> four tangent planes -> axis and radius (``solver``, paper Sec. 3, Eq. 5-7), with propagated
                  uncertainty and the sides' bias
               -> cylinder, cone or neither (``shape``), the visible package's axial extent
               -> the core tube about the axis (``core_tube``) -> the method's radius (``methods``) and the flags.
Where candidates come from and which must stand is the callers' (``trial``, ``boxes``, ``measure``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.core.vision import baselines, methods
from app.core.vision.camera import Eye, StereoCalibration
from app.core.vision.core_tube import columns_on_rows, find_core_tube
from app.core.vision.edges import Silhouette
from app.core.vision.errors import NoBobbinError, VisionError
from app.core.vision.localise import Candidate, Region, Roi
from app.core.vision.match import match_right
from app.core.vision.planes import Planes
from app.core.vision.reading import BobbinMeasurement, MeasureOptions
from app.core.vision.shape import (
    ConeFit,
    ShapeVerdict,
    classify,
    fit_cone,
    fit_cone_with_covariance,
    yarn_volume_mm3,
)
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
from app.core.vocabulary import CoreSource, Flag, Shape

FloatArray = NDArray[np.float64]


# How far the two eyes' core radii may differ (at least): the stubs are short (30-80 rows), so each eye's pair
# of lines carries more of the texture's and the chroma's bias than its sigma says; the tube search
# (``core_tube``) already demands one radius that puts a step on all four lines, which is what rejects a
# texture edge taken for a side (those differ by millimetres). Foreign sample, tight box: the eyes of the
# cores found within 0.4 mm of the truth differed by 0.04-0.56 mm.
CORE_AGREE_MM = 0.6


MAX_RIGHT_TRIES = 3


def _axis_columns(fit: CircleFit, calib: StereoCalibration, eye: Eye, rows: NDArray[np.int64]) -> FloatArray:
    """Raw-image column of the solved axis on each raw row of ``eye``."""
    rect = calib.rect
    point, direction = rect.R1.T @ fit.axis_point_mm, rect.R1.T @ fit.axis_dir  # left camera frame
    # Points along the axis within the field of view only: the distortion polynomial folds back on
    # itself far outside the image and would give nonsense columns.
    t = np.linspace(-0.45, 0.45, 181) * float(point[2])
    pts = point[None, :] + t[:, None] * direction[None, :]
    return columns_on_rows(pts, eye, rows)


def near_border(regions: list[Region | None], size: tuple[int, int], margin: int) -> bool:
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


@dataclass(frozen=True)
class _Package:
    """The package as both eyes' silhouettes fit it: the right eye's matched candidate, the four sides (each
    eye's picks among their alternatives), the tangent solution and the sides' bends."""

    other: Candidate
    sil_l: Silhouette
    sil_r: Silhouette
    solved: Solved
    picks: Picks
    bends: SideBends


def _package(cand: Candidate, matches: list[Candidate], gray_l: Planes, gray_r: Planes, calib: StereoCalibration,
             solver: str) -> _Package:
    """Stage 1: the package's sides in both eyes and the circle they fit. The best-ranked right candidate
    normally is the bobbin; where neighbours look alike, the one whose tangents agree with the left eye's is
    (up to ``MAX_RIGHT_TRIES``). Raises ``NoBobbinError`` naming the eye where too few rows of edge are clean."""
    eye_l, eye_r = calib.eyes()
    sil_l = package_silhouette(gray_l, [cand.package], eye_l, outline_px=cand.outline_px)
    if sil_l is None:
        raise NoBobbinError("left eye: too few rows of clean silhouette edge to fit the package sides")
    tried: list[tuple[float, _Package]] = []
    for other in matches[:MAX_RIGHT_TRIES]:
        sil_r = package_silhouette(gray_r, [other.package], eye_r, outline_px=other.outline_px)
        if sil_r is None:
            continue
        bends = SideBends(calib, (cand.package, other.package), (gray_l, gray_r), (sil_l, sil_r))
        best = consistent_sides(calib, sil_l, sil_r, solver, bends)
        if best is None:
            continue
        disagreement, left, right, solved, picks = best
        tried.append((disagreement, _Package(other, left, right, solved, picks, bends)))
        if disagreement < LR_AGREE_SIGMA:
            break
    if not tried:
        raise NoBobbinError("right eye: too few rows of clean silhouette edge in any of "
                            f"{len(matches[:MAX_RIGHT_TRIES])} matched outlines")
    return min(tried, key=lambda item: item[0])[1]


def _package_flags(calib: StereoCalibration, pkg: _Package, shape: _ShapeResult, axis_fit: CircleFit,
                   solver: str, options: MeasureOptions) -> tuple[float, float, float, FloatArray, list[str]]:
    """Stage 2: the package's radius and sigma (the cone's where the package is no cylinder), its axis's
    distance and mid-height point (left camera frame) and the package's flags: (radius, sigma, distance, centre,
    flags). The template score's flag waits for the core tube (``measure_candidate``)."""
    fit = pkg.solved.fit
    radius, sigma = fit.radius_mm, pkg.solved.sigma_mm
    diff = fit.radius_left_mm - fit.radius_right_mm  # the two eyes' radii
    if shape.verdict.shape != Shape.CYLINDER:
        radius, sigma = shape.cone.radius_mm, shape.sigma_radius_mm
        diff = shape.cone.radius_left_mm - shape.cone.radius_right_mm
    # Two estimates of the sides' systematic offsets: the one each side's own evidence predicts, and the one
    # the eyes' disagreement shows. They estimate one thing, so the larger counts, not both.
    located = located_bias_mm(calib, pkg.sil_l, pkg.sil_r, solver)
    sigma = math.hypot(sigma, max(located, side_bias_mm(diff, pkg.solved.sigma_lr_mm)))
    # Geometry of the axis, in the left camera frame (rectified frame rotated back by R1^T).
    a_rect, p_rect = axis_fit.axis_dir, axis_fit.axis_point_mm  # a cone's: at the visible mid-height
    centre = calib.rect.R1.T @ p_rect
    distance = float(np.linalg.norm(p_rect - (p_rect @ a_rect) * a_rect))
    flags: list[str] = []
    lo, hi = options.working_range_mm
    if not lo <= distance <= hi:
        flags.append(Flag.OUTSIDE_WORKING_RANGE)
    if shape.verdict.shape == Shape.UNKNOWN:
        flags.append(Flag.SHAPE_INCONSISTENT)
    if abs(diff) > max(LR_AGREE_SIGMA * pkg.solved.sigma_lr_mm, 0.3):
        flags.append(Flag.LEFT_RIGHT_DISAGREE)
    return radius, sigma, distance, centre, flags


def _core(gray: tuple[Planes, Planes], boxes: tuple[tuple[int, int, int, int], tuple[int, int, int, int]],
          calib: StereoCalibration, axis_fit: CircleFit, package_radius_mm: float, trace: Trace | None
          ) -> tuple[float | None, Silhouette | None, Silhouette | None]:
    """Stage 3: the core tube's radius where both eyes' stubs fit one tube about the package's axis (``core_tube``:
    one radius that puts a step on all four of the tube's lines), else None; and each eye's tube silhouette."""
    rect = calib.rect
    tube = find_core_tube(gray, boxes, calib, rect.R1.T @ axis_fit.axis_point_mm, rect.R1.T @ axis_fit.axis_dir,
                          package_radius_mm)
    c_l, c_r = tube.silhouettes if tube.silhouettes is not None else (None, None)
    if trace is not None:
        trace.note(f"core tube: {tube.reason}")
        for eye, core_sil in (("left", c_l), ("right", c_r)):
            for px, py in (core_sil.raw_points if core_sil is not None else ()):
                trace.edge_points(eye, px, py, kind="core")
    if c_l is None or c_r is None:
        return None, c_l, c_r
    try:
        core = solve_tangents(calib, c_l, c_r, "bisector", axis=axis_fit.axis_dir)
    except VisionError:
        return None, c_l, c_r
    # Both eyes' tangent pairs must give the same tube, as for the package: a texture edge taken for a stub's
    # side gives each eye another radius (issue 10).
    core_agrees = abs(core.fit.radius_left_mm - core.fit.radius_right_mm) <= max(4.0 * core.sigma_lr_mm,
                                                                             CORE_AGREE_MM)
    if 0 < core.fit.radius_mm < package_radius_mm and core_agrees:
        return core.fit.radius_mm, c_l, c_r
    return None, c_l, c_r


def measure_candidate(cand: Candidate, right_cands: list[Candidate], gray_l: Planes,
                      gray_r: Planes, calib: StereoCalibration, options: MeasureOptions,
                      roi: Roi | None, sgbm: baselines.SgbmDepth | None, trace: Trace | None = None,
                      stands: Callable[[BobbinMeasurement, MeasureOptions], None] | None = None) -> BobbinMeasurement:
    """One candidate measured (the stages in the module docstring). ``stands`` (the caller holds the final
    reading to it too): where the radius is the solver's, it is also asked before the core tube search, which
    none of its tests needs, so that a candidate that cannot stand is spared that search (a patrol box tries up
    to ``boxes.ROI_PAIR_TRIES``)."""
    rect = calib.rect
    matches = match_right(cand, right_cands, calib, options.search_range_mm)
    if not matches:
        raise NoBobbinError(f"right eye: none of {len(right_cands)} outlines lies on the same rectified rows with "
                            "a disparity in the search range and a similar width")
    chosen = methods.method(options.method)
    pkg = _package(cand, matches, gray_l, gray_r, calib, chosen.solver)
    other, sil_l = pkg.other, pkg.sil_l
    if trace is not None:
        _trace_package(trace, calib, sil_l, pkg.sil_r, other, pkg.solved.fit)
    shape = _shape(calib, sil_l, pkg.sil_r, pkg.solved, cand.package, *pkg.bends.worst(pkg.picks))
    # A cone's silhouette planes do not share the cylinder fit's axis; the core tube shares the cone's.
    axis_fit = pkg.solved.fit if shape.verdict.shape == Shape.CYLINDER else replace(
        pkg.solved.fit, axis_point_mm=shape.cone.axis_point_mm, axis_dir=shape.cone.axis_dir)
    radius, sigma, distance, centre, flags = _package_flags(calib, pkg, shape, axis_fit, chosen.solver, options)
    score = cand.score if cand.outline_score is None else cand.outline_score
    x, y, w, h = roi.as_list() if roi is not None else cand.package.bbox

    def reading(radius: float, sigma: float, core_radius: float | None, core_source: str | None
                ) -> BobbinMeasurement:
        margin = None if core_radius is None else radius - core_radius
        return BobbinMeasurement(
            radius_mm=float(radius), core_radius_mm=core_radius, core_source=core_source, margin_mm=margin,
            distance_mm=distance, center_mm=(float(centre[0]), float(centre[1]), float(centre[2])),
            uncertainty_mm=sigma, roi=(x, y, w, h), match_score=score, flags=sorted(flags),
            **shape.fields(radius, core_radius),
        )

    if stands is not None and not chosen.own_radius:
        stands(reading(radius, sigma, None, None), options)  # raises where it cannot stand

    core_radius, c_l, c_r = _core((gray_l, gray_r), (cand.package.bbox, other.package.bbox), calib, axis_fit,
                                  pkg.solved.fit.radius_mm, trace)
    core_source = None if core_radius is None else CoreSource.MEASURED
    if core_source == CoreSource.MEASURED and cand.cored_score is not None:
        # The bobbin's signature is its core tube on the package's axis. The side-pair localiser looks for the stub
        # as a pair of its own on a quarter-size image, 80 px tall at least; a tube that stands out 20-40 mm shows
        # 17-96 px at 500-800 mm (the foreign sample: 14 of its 15 readings had no stub found there and all 15 were
        # flagged low_match_score, though 13 measured their core here). The core tube stage found it at full scale,
        # one radius about the solved axis in both eyes: that is the evidence the score lacked. (``outline_score``: the
        # outline's score as the localiser handed it over, on its own rows, ``side_pairs._outline_evidence``.)
        score = cand.cored_score
    if score < options.min_match_score:
        flags.append(Flag.LOW_MATCH_SCORE)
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
    if near_border([cand.package, other.package], size, options.border_px) or any(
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
           bend: float, bent_side: str) -> _ShapeResult:
    """Cylinder, cone or neither, from the four silhouette planes and the straightness of the outline
    (``bend``: the worst side's, ``bent_side``, ``SideBends.worst``)."""
    rect = calib.rect
    edges = [sil_l.left, sil_l.right, sil_r.left, sil_r.right]
    ref_y = 0.5 * (sil_l.left.y_ref + sil_l.right.y_ref)
    first = fit_cone(edge_planes(rect.P1, rect.P2, edges), wedge_interior(rect.P1, rect.P2, edges, ref_y),
                     pkg.fit.axis_point_mm)
    s_top, s_bottom = _axial_extent(first, package, calib)
    mid = 0.5 * (s_top + s_bottom)
    # Again with the reference at mid-height, so that the propagated sigma is that of the radius there.
    cone, cov = fit_cone_with_covariance(rect.P1, rect.P2, edges, ref_y, first.moved_to(mid).axis_point_mm)
    verdict = classify(cone, math.sqrt(max(cov[0, 0], 0.0)), profile_px(package), bend, bent_side=bent_side)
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


def continued(m: BobbinMeasurement, cand: Candidate, cands: list[Candidate]) -> BobbinMeasurement:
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
