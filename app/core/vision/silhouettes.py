"""A package's silhouette in each eye, and the four tangent lines that one circle fits (issue 10, item 6).

- ``package_silhouette``: the rows of a coarse outline on the package's straight sides, and the sub-pixel
  side lines fitted there (``edges``);
- ``solve_tangents``: the circle tangent to the four lines, with its propagated sigma (``solver``);
- ``consistent_sides``: where the located sides disagree between the eyes or bend, the combination of each
  side's alternatives on which both eyes' radii agree (four tangents over-determine the circle).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from app.core.vision.camera import Eye, StereoCalibration
from app.core.vision.edges import ALTERNATIVE_APART_PX, SideFit, Silhouette, measure_silhouette, moved_px
from app.core.vision.errors import VisionError
from app.core.vision.localise import Region
from app.core.vision.solver import CircleFit, EdgeLine, fit_circle_with_covariance
from app.core.vision.straightness import Picks, Planes, SideBends

FloatArray = NDArray[np.float64]

# Rows of a cell whose width is at least this fraction of its typical width belong to the straight sides.
SIDE_WIDTH_FRACTION = 0.9
# Rows trimmed off each end of the straight sides (the end faces curve into them).
END_TRIM_PX, END_TRIM_FRACTION = 4, 0.04


def side_rows(rows: NDArray[np.int64], left: FloatArray, right: FloatArray) -> NDArray[np.bool_]:
    """Rows of a cell on its straight sides: wide enough, in the longest run, ends trimmed."""
    width = right - left
    if len(width) == 0:
        return np.zeros(0, bool)
    typical = float(np.percentile(width, 75))
    ok = width >= SIDE_WIDTH_FRACTION * typical
    # Longest contiguous run of qualifying rows.
    best_start, best_len, start = 0, 0, None
    for i, flag in enumerate(np.append(ok, False)):
        if flag and start is None:
            start = i
        elif not flag and start is not None:
            if i - start > best_len:
                best_start, best_len = start, i - start
            start = None
    keep = np.zeros(len(rows), bool)
    trim = int(END_TRIM_PX + END_TRIM_FRACTION * best_len)
    if best_len > 2 * trim:
        keep[best_start + trim:best_start + best_len - trim] = True
    return keep


def package_silhouette(gray: Planes, regions: list[Region], eye: Eye, min_points: int = 12,
                       outline_px: int | None = None) -> Silhouette | None:
    """Both sides of a package in one eye from its coarse outline(s) (``regions``): the rows of the straight
    sides (``side_rows``), the sub-pixel lines fitted on them (``edges.measure_silhouette``); None where too
    few rows are usable."""
    rows_all, left_all, right_all = [], [], []
    for region in regions:
        rows, left, right = region.row_extent()
        keep = side_rows(rows, left, right)
        rows_all.append(rows[keep])
        left_all.append(left[keep])
        right_all.append(right[keep])
    rows_cat = np.concatenate(rows_all)
    if len(rows_cat) < min_points:
        return None
    return measure_silhouette(gray, rows_cat, np.concatenate(left_all), np.concatenate(right_all), eye,
                              min_points=min_points, outline_px=outline_px)


@dataclass(frozen=True)
class Solved:
    fit: CircleFit
    sigma_mm: float
    sigma_lr_mm: float  # sigma of the left-minus-right radius difference


def solve_tangents(calib: StereoCalibration, left: Silhouette, right: Silhouette, solver: str,
                   axis: FloatArray | None = None) -> Solved:
    """The circle tangent to the four lines (``solver``: ``bisector``, paper Eq. 5-7, or ``eq6``, Eq. 6),
    with its radius's propagated sigma and that of the two eyes' radius difference."""
    rect = calib.rect
    edges = [left.left, left.right, right.left, right.right]
    ref_y = 0.5 * (left.left.y_ref + left.right.y_ref)
    fit, cov = fit_circle_with_covariance(rect.P1, rect.P2, edges, ref_y, solver=solver, axis=axis)
    return Solved(fit, float(np.sqrt(cov[0, 0])), float(np.sqrt(cov[1, 1])))


def located_bias_mm(calib: StereoCalibration, left: Silhouette, right: Silhouette, solver: str) -> float:
    """One sigma of the radius from the four sides' systematic offsets (``EdgeLine.bias_px``), each side's
    independent of the others': the same propagation as the noise, through offsets alone."""
    edges = [replace(e, cov=np.diag([0.0, e.bias_px**2]))
             for e in (left.left, left.right, right.left, right.right)]
    if not any(e.bias_px > 0 for e in edges):
        return 0.0
    ref_y = 0.5 * (left.left.y_ref + left.right.y_ref)
    _, cov = fit_circle_with_covariance(calib.rect.P1, calib.rect.P2, edges, ref_y, solver=solver)
    return float(np.sqrt(cov[0, 0]))


LR_AGREE_SIGMA = 4.0  # the two eyes' radii agree within this many sigmas of their difference


def consistent_sides(calib: StereoCalibration, sil_l: Silhouette, sil_r: Silhouette, solver: str,
                     bends: SideBends) -> tuple[float, Silhouette, Silhouette, Solved, Picks] | None:
    """The four tangent lines that one circle fits: (disagreement in sigmas, left, right, solution, picks).

    The located sides stand where the two eyes' radii agree and every side is straight. Otherwise the
    sides' alternatives (``edges.measure_silhouette``: lines outside the located one, and the one aimed on
    the colour plane that best separates yarn from wall) are tried: only straight ones
    (``SideBends.straight``), outermost first, because texture stripes lie inside a silhouette and never
    outside it. Four tangents over-determine the circle (paper Sec. 3: three unknowns), so a texture line
    or a shadow edge taken for a side shows as the two eyes' radii disagreeing. Where no straight
    combination agrees, one side may be another object's edge in one eye only (``_completed``). Where that
    fails too, the located sides are returned, to be flagged.
    """
    def solve(picks: Picks) -> tuple[float, Silhouette, Silhouette, Solved, Picks] | None:
        left, right = sil_l.choose(picks[0]), sil_r.choose(picks[1])
        try:
            solved = solve_tangents(calib, left, right, solver)
        except VisionError:
            return None
        disagreement = abs(solved.fit.radius_left_mm - solved.fit.radius_right_mm) / max(solved.sigma_lr_mm, 1e-6)
        return disagreement, left, right, solved, picks

    located = solve(((0, 0), (0, 0)))
    if located is not None and located[0] < LR_AGREE_SIGMA and all(
            bends.straight(e, k, 0) for e in (0, 1) for k in (0, 1)):
        return located
    # Per eye and side, the straight alternatives, outermost first (left sides: smallest x).
    ranked = []
    for e, sil in enumerate((sil_l, sil_r)):
        for k, alts in enumerate(sil.alternatives):
            outward = -1.0 if k == 0 else 1.0
            position = [outward * a.line.x_ref for a in alts]
            order = sorted(range(len(alts)), key=position.__getitem__, reverse=True)
            ranked.append([(rank, i) for rank, i in enumerate(order) if bends.straight(e, k, i)])
    if all(ranked):
        combos = sorted(itertools.product(*ranked), key=lambda c: sum(rank for rank, _ in c))
        for (_, ll), (_, lr), (_, rl), (_, rr) in combos[:MAX_SIDE_COMBINATIONS]:
            if (ll, lr, rl, rr) == (0, 0, 0, 0) or _shifted(sil_l, ll, lr) or _shifted(sil_r, rl, rr):
                continue
            tried = solve(((ll, lr), (rl, rr)))
            if tried is not None and tried[0] < LR_AGREE_SIGMA:
                return tried
    return _completed(calib, sil_l, sil_r, bends, solve) or located


COMPLETED_MIN_ROWS = 0.8  # a completed side holds a step on this share of the rows its located one did
COMPLETED_MAX_RMS_PX = 1.0  # ... and its rows scatter by at most this about its line


def _completed(calib: StereoCalibration, sil_l: Silhouette, sil_r: Silhouette, bends: SideBends,
               solve: Callable[[Picks], tuple[float, Silhouette, Silhouette, Solved, Picks] | None]
               ) -> tuple[float, Silhouette, Silhouette, Solved, Picks] | None:
    """Where one eye's side is another object's edge: the side located where the other three put it.

    The eyes see a package's neighbours from 60 mm apart, so a neighbour, a post or a shadow can touch the
    package in one eye's view and stand clear of it in the other's; that eye's outline then takes the
    neighbour's edge for the package's side, the package's own step beside it too weak to be held as a side
    on its own (foreign sample c009: the right eye's left side 27.7 px out on a neighbour, the package's step on
    a tiled wall whose joints step as much as it does). Three tangents fix the circle (paper Sec. 3: three
    unknowns), and so the fourth line (``_fourth_tangent``); the side is then searched within ``REFINE_PX``
    of it. Because that search is aimed where the four agree, their agreement is no longer independent
    evidence, so the completed side must stand on its own: *inside* the located one (the located side was
    beyond the package: an outer edge; texture stripes inside are the outer alternatives' case), on most of
    the located side's rows (``COMPLETED_MIN_ROWS``), straight on its rows (``COMPLETED_MAX_RMS_PX``) and over
    the package's whole outline (``SideBends.straight``), with the other three straight too; and, checked where
    it is located (``Silhouette.near``, ``edges._beside_is_background``), with another material between it and
    the located side than the package inside it, stepping like a boundary of two materials (a texture stripe
    predicted from three sides one of which is wrong has yarn on both sides and steps a fraction as much). Of
    the four sides, the one whose completion agrees best is taken."""
    sils = (sil_l, sil_r)
    best = None
    for e, k in ((0, 0), (0, 1), (1, 0), (1, 1)):
        near = sils[e].near
        predicted = _fourth_tangent(calib, sils, e, k)
        if near is None or predicted is None:
            continue
        located = (sils[e].left, sils[e].right)[k]
        fit = near(k, *predicted)
        if fit is None or not _completes(fit, located, k):
            continue
        i = sils[e].add_alternative(k, fit)
        picks = [[0, 0], [0, 0]]
        picks[e][k] = i
        chosen: Picks = ((picks[0][0], picks[0][1]), (picks[1][0], picks[1][1]))
        if not all(bends.straight(ee, kk, chosen[ee][kk]) for ee in (0, 1) for kk in (0, 1)):
            continue
        tried = solve(chosen)
        if tried is not None and tried[0] < LR_AGREE_SIGMA and (best is None or tried[0] < best[0]):
            best = tried
    return best


def _completes(fit: SideFit, located: EdgeLine, side: int) -> bool:
    """Whether a side found near the fourth tangent may stand for the located one (``_completed``)."""
    inward = 1.0 if side == 0 else -1.0
    return (inward * moved_px(located, fit.line) > ALTERNATIVE_APART_PX
            and fit.line.n_points >= COMPLETED_MIN_ROWS * located.n_points
            and fit.line.residual_px <= COMPLETED_MAX_RMS_PX)


def _fourth_tangent(calib: StereoCalibration, sils: tuple[Silhouette, Silhouette], eye: int, side: int
                    ) -> tuple[FloatArray, FloatArray] | None:
    """Rectified points (x, y) of side ``side`` of eye ``eye`` as the other three sides put it: on each of 9
    rows the circle tangent to their three rays in that row's horizontal plane, and its other tangent from
    this eye's centre. (Exact for an axis along the image columns; for a leaning one the aim is off by far
    less than the ``REFINE_PX`` window it is searched in.) None where the three do not fix a circle."""
    rect = calib.rect
    focal = float(rect.P1[0, 0])
    cx = (float(rect.P1[0, 2]), float(rect.P2[0, 2]))
    centre_x = (0.0, -float(rect.P2[0, 3]) / float(rect.P2[0, 0]))  # the eyes' centres on the baseline, mm
    lines = {(e, k): (sils[e].left, sils[e].right)[k] for e in (0, 1) for k in (0, 1)}
    known = [key for key in lines if key != (eye, side)]
    lo = max(lines[key].y_span[0] for key in known)
    hi = min(lines[key].y_span[1] for key in known)
    if hi - lo < 10:
        return None
    ys = np.linspace(lo, hi, 9)
    xs = np.empty_like(ys)
    for j, y in enumerate(ys):
        # n . (c - O) = r for each ray, n its normal towards the circle: (c_x, c_z, r) from three.
        a, b = np.empty((3, 3)), np.empty(3)
        for row, (e, k) in enumerate(known):
            line = lines[(e, k)]
            dx, dz = (line.slope * (y - line.y_ref) + line.x_ref - cx[e]) / focal, 1.0
            norm = math.hypot(dx, dz)
            nx, nz = (dz / norm, -dx / norm) if k == 0 else (-dz / norm, dx / norm)
            a[row], b[row] = (nx, nz, -1.0), nx * centre_x[e]
        try:
            c_x, c_z, radius = np.linalg.solve(a, b)
        except np.linalg.LinAlgError:
            return None
        dist = math.hypot(c_x - centre_x[eye], c_z)
        if radius <= 0 or c_z <= 0 or dist <= radius:
            return None
        theta, alpha = math.atan2(c_x - centre_x[eye], c_z), math.asin(radius / dist)
        xs[j] = cx[eye] + focal * math.tan(theta - alpha if side == 0 else theta + alpha)
    return xs, ys


def _shifted(sil: Silhouette, left_pick: int, right_pick: int) -> bool:
    """Both of an eye's sides replaced by lines beside the located ones on the same side: the eye's outline
    moved sideways, not made wider or narrower. The four tangents cannot check that: moving one eye's two
    lines together changes the disparity, so the depth and both eyes' radii alike, and they still agree (a
    workshop render: one side bent by a box behind it, and a texture line inside one side with a colour
    fringe outside the other agreed, 18 mm too near and 2.1 mm small). Texture stripes lie inside a
    silhouette and outer lines outside it: a true correction moves the two sides apart or together."""
    if left_pick == 0 or right_pick == 0:
        return False
    alts = sil.alternatives
    def moved(k: int, pick: int) -> float:
        return moved_px(alts[k][0].line, alts[k][pick].line)
    return moved(0, left_pick) * moved(1, right_pick) > 0


MAX_SIDE_COMBINATIONS = 36  # side alternatives solved at most per right-eye candidate
