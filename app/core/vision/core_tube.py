"""The core tube's silhouette in both eyes, searched as one radius about the package's solved axis (issue 10).

Why: the tube shows only as short stubs above and below the package (often 20-80 rows), and its surface
is textured (a photographed card or plastic tube in the foreign sample). Walking outwards from the axis
and taking the first clear step on each row (the method before issue 10's work) takes a
texture line for a side wherever there is one; the two eyes then rarely agree and the core was measured
in 0-1 of 16 foreign frames.

What is known once the package is solved: the tube is a cylinder *on the package's axis* (paper Sec. 3:
the core shares the package's axis). Its only unknown is its radius. For each candidate radius the four
silhouette lines (two per eye) are predicted exactly: the generator lines where the tangent planes from
each optical centre touch the cylinder (shared/reference/geometry.md Sec. 2), projected through each eye's
lens. A texture line fits one of the four at some radius; only the tube's silhouette fits all four at
the same radius. So:

1. per eye, the stub rows just above and below the package (``STUB_REACH`` of its height);
2. for every candidate radius (``RADIUS_RANGE`` of the package's, in steps of about half a pixel), on each
   of the four predicted lines, the rows where a step stands out of the texture around it, within 1 px
   of the line (``STEP_RATIO``), and the longest run of such rows that both lines of an eye share and that
   starts near the package's end (a stacked bobbin is coaxial too, but beyond a gap): one of the two lines
   within its end face's ellipse and ``SETTLE_ROWS`` of where the package's own two lines stop holding steps,
   the other within ``START_WITHIN`` of the box's height (all of it so where the package's lines hold none);
3. the radius whose *weakest* line has the longest run wins, if that run is long enough to fit, both eyes
   on the same end of the tube where one end holds such a run in both; where the winning run lasts to the
   edge of the search (the image's border, or the reach) no core is read: a coaxial bobbin's package, too
   close to show the gap that ``START_WITHIN`` looks for, runs on where a stub ends;
4. the lines are then located to a fraction of a pixel by the ordinary silhouette fit (``edges``), aimed
   within ``AIM_PX`` of the prediction, on the rows of the runs; ``measure`` solves them with the axis
   fixed, as before, and keeps the core only where both eyes agree on its radius.

Pure numpy and OpenCV; arrays (H, W) float32 planes, points in the left camera frame (mm).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from app.core.vision.camera import Eye, StereoCalibration
from app.core.vision.edges import Silhouette, measure_silhouette
from app.core.vision.kernels import bridged_runs, curve_columns, row_profiles

FloatArray = NDArray[np.float64]

# The tube's radius as a fraction of the package's. Up to 0.92, not 0.75 (2026-12-22): a bobbin with a few mm of
# yarn left, the reading that matters most, has a core of 0.8-0.95 of its radius, and with 0.75 such a core was
# never measured (the margin came from the bobbin type's core radius, not the tube on the spindle). Chosen on 30
# renders with cores 0.6-0.9 of the package (cores at 0.78-0.9: 14 of 15 measured, within 0.10 mm; 0 of 11 at
# 0.85-0.9 before), checked on the foreign sample (c009, 0.78: +0.045 mm; no other reading changed) and on 100
# render boxes (identical). Above about 0.92 the tube's lines come within a pixel or two of the package's own.
RADIUS_RANGE = (0.12, 0.92)
STUB_REACH = 0.45  # stub rows: this fraction of the package's height above and below it
INSET = 0.08  # ... starting this fraction inside it: a side pair's rows stop short of the package's end faces
# The tube's run starts at the package's end (within this many rows past the inset): a stacked bobbin above or
# below is coaxial too, and its package would fit all four lines at its own radius (Table 1, workshop scenes
# 3 and 5: "cores" 27 and 52 mm off), but it starts only beyond a gap.
SETTLE_ROWS = 24
# ... counted from this fraction of the package's height into the band: the band starts INSET inside the box,
# and a side pair's box stops short of the package's end faces by up to 6 % of its height on the foreign sample.
START_WITHIN = 0.18
GAP_ROWS = 3  # a run may miss the step on this many rows in a row
EXTENSIONS = 4  # a stub's rows are reached out past the package's own end at most this many times
STEP_RATIO = 2.0  # a step stands out where it is this many times the mean step within +-TEXTURE_PX
TEXTURE_PX = 14
MIN_STEP = 4.0  # grey levels per pixel: below this no step counts
MIN_RUN_ROWS = 16  # the weakest of the four lines must hold a run this long
AIM_PX = 3  # the silhouette fit searches this far either side of the predicted line


@dataclass(frozen=True)
class TubeSearch:
    """What the search found: the radius it predicted the lines for, and the weakest line's run."""

    radius_mm: float
    weakest_run_rows: int
    silhouettes: tuple[Silhouette, Silhouette] | None  # left eye, right eye; None where a fit failed
    reason: str


def tangent_generators(point: FloatArray, direction: FloatArray, radius_mm: float, centre: FloatArray,
                       half_length_mm: float, n: int = 64) -> tuple[FloatArray, FloatArray] | None:
    """The two generator lines of a cylinder (axis ``point`` + t ``direction``) that the tangent planes
    from ``centre`` touch, as (n, 3) points each over +-``half_length_mm``; None when the centre is
    inside the cylinder."""
    lines, valid = _generators(point, direction, np.array([radius_mm]), centre, half_length_mm, n)
    return (lines[0, 0], lines[0, 1]) if valid[0] else None


def _generators(point: FloatArray, direction: FloatArray, radii_mm: FloatArray, centre: FloatArray,
                half_length_mm: float, n: int) -> tuple[FloatArray, NDArray[np.bool_]]:
    """``tangent_generators`` for every radius at once: (R, 2, n, 3) points and (R,) whether the centre is
    outside the cylinder (where it is not, the points are meaningless). The tube search scores 40-50 radii
    per bobbin; one array pass instead of one call per radius (issue 11)."""
    a = direction / np.linalg.norm(direction)
    v = centre - point
    v = v - (v @ a) * a
    dist = float(np.linalg.norm(v))
    vh = v / dist
    # a x vh, written out: np.cross costs more than the rest on 3-vectors.
    wh = np.array([a[1] * vh[2] - a[2] * vh[1], a[2] * vh[0] - a[0] * vh[2], a[0] * vh[1] - a[1] * vh[0]])
    valid = dist > radii_mm
    cos_phi = np.where(valid, radii_mm / dist, 0.0)
    sin_phi = np.sqrt(1.0 - cos_phi**2)
    t = np.linspace(-half_length_mm, half_length_mm, n)
    lines = np.empty((len(radii_mm), 2, n, 3))
    for k, sign in enumerate((-1.0, 1.0)):
        q = point + radii_mm[:, None] * (cos_phi[:, None] * vh + sign * sin_phi[:, None] * wh)  # (R, 3)
        lines[:, k] = q[:, None, :] + t[None, :, None] * a[None, None, :]
    return lines, valid


def columns_on_rows(pts: FloatArray, eye: Eye, rows: NDArray[np.int64]) -> FloatArray:
    """Raw column on each raw row of the curve that 3-D points (n, 3) project to in ``eye``."""
    return _columns_of(eye.project(pts.reshape(-1, 3)), rows)


def _columns_of(uv: FloatArray, rows: NDArray[np.int64]) -> FloatArray:
    """Raw column on each raw row of projected curves (..., n, 2): (..., len(rows)). Each curve sorted by row (one
    numpy sort for all), then interpolated in one compiled call (``kernels.curve_columns``, numpy's interpolation)."""
    curves = np.asarray(uv, np.float64).reshape(-1, uv.shape[-2], 2)
    order = np.argsort(curves[:, :, 1], axis=1)
    xp = np.ascontiguousarray(np.take_along_axis(curves[:, :, 1], order, axis=1))
    fp = np.ascontiguousarray(np.take_along_axis(curves[:, :, 0], order, axis=1))
    return curve_columns(xp, fp, rows.astype(np.float64)).reshape(*uv.shape[:-2], len(rows))


def _gradient_band(planes: Sequence[NDArray[np.float32]], rows: NDArray[np.int64], x0: int, x1: int) -> FloatArray:
    """(len(rows), x1 - x0) strongest absolute horizontal gradient over the planes, on ``rows`` (the
    [1, 2, 1] mean of three rows) and columns x0 .. x1 - 1."""
    w = planes[0].shape[1]
    assert x0 >= 1 and x1 <= w - 1, (x0, x1, w)  # the caller keeps a column either side inside the image
    # The row means in one compiled pass per plane (``kernels.row_profiles``, the same float32 sums as numpy's):
    # gathering three rows of every plane with index arrays cost 1 ms a band (issue 11).
    starts = np.full(len(rows), x0 - 1, np.int64)
    best = np.zeros((len(rows), x1 - x0))
    for plane in planes:
        prof = row_profiles(plane, rows, starts, x1 - x0 + 2, False)
        best = np.maximum(best, np.abs(0.5 * (prof[:, 2:] - prof[:, :-2])))
    return best


def _texture_level(grad: FloatArray) -> FloatArray:
    """(rows, cols) the mean of ``grad`` within +-TEXTURE_PX columns: the texture's own step level. (A mean,
    not a median: one silhouette among 29 columns raises it by a few percent, and it is a box filter.)"""
    return np.asarray(cv2.blur(grad, (2 * TEXTURE_PX + 1, 1), borderType=cv2.BORDER_REPLICATE), np.float64)


def _step_map(grad: FloatArray, level: FloatArray) -> NDArray[np.bool_]:
    """(rows, cols) where a step within 1 px of the column stands out of the texture around it (``level``);
    the outermost columns are never steps (no neighbour on one side)."""
    near = grad.copy()
    near[:, 1:] = np.maximum(near[:, 1:], grad[:, :-1])
    near[:, :-1] = np.maximum(near[:, :-1], grad[:, 1:])
    steps = near >= np.maximum(MIN_STEP, STEP_RATIO * level)
    steps[:, 0] = steps[:, -1] = False
    return steps


def _hits(steps: NDArray[np.bool_], x0: int, cols: FloatArray) -> NDArray[np.bool_]:
    """(..., rows) where the step map (band from column x0) holds a step within 1 px of ``cols`` (..., rows)."""
    n, width = steps.shape
    c = np.round(cols).astype(np.int64) - x0
    inside = (c >= 1) & (c < width - 1)
    return inside & steps[np.arange(n), np.clip(c, 0, width - 1)]


def _longest_runs(hits: NDArray[np.bool_], start_within: int | None = None
                  ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Per row of ``hits`` (R, N): (start, length) of its longest run of hits, gaps of up to GAP_ROWS bridged,
    among the runs that start within ``start_within`` columns of index 0 (any, where None); (0, 0) where
    there is none; the first of equally long runs. (R,) starts and (R,) lengths (compiled:
    ``kernels.bridged_runs``)."""
    n = hits.shape[1]
    return bridged_runs(np.ascontiguousarray(hits, np.bool_), n if start_within is None else int(start_within),
                        GAP_ROWS)


def _package_end(steps: NDArray[np.bool_], x0: int, cols: FloatArray) -> int | None:
    """Index into a stub's rows (walking outwards) where the package's own two silhouette lines (``cols``, (2, rows):
    predicted at its solved radius) stop holding steps: the end of the run, gaps of up to GAP_ROWS bridged, in
    which both lines hold one, where that run starts within GAP_ROWS of the stub's first row (inside the
    package, ``INSET``). None where they hold nothing there (too little contrast to tell). Both: one line alone
    runs on along any collinear edge (a post, a shadow; on a Table 1 render the left line held 45 rows past the
    package's top, where both ended within 4 rows of each other in the two eyes)."""
    hits = _hits(steps, x0, cols)
    starts, lengths = _longest_runs((hits[0] & hits[1])[None, :], GAP_ROWS)
    return int(starts[0] + lengths[0]) if lengths[0] > 0 else None


def _end_allowance(rows: NDArray[np.int64], end: int, package_line: FloatArray, uv: FloatArray, eye: Eye,
                   package_radius_mm: float, focal_px: float) -> int:
    """How far into a stub's rows the tube's run may start, the package's lines ending at index ``end``: that
    end, plus the half-height of the end face's ellipse there (the tube comes out of the end face's middle, seen
    up to that much beyond the package's lines), plus ``SETTLE_ROWS``. ``package_line``: its two generator lines
    (2, n, 3), left camera frame; ``uv``: the same in ``eye``'s raw pixels (2, n, 2)."""
    # The point of the package's line at its end row: the end face's ellipse there has a half-height of
    # R |cos(ray, axis)| f / |ray| (the circle seen tilted by the ray's angle to the end face).
    row = float(rows[min(end, len(rows) - 1)])
    line = package_line[0]
    order = np.argsort(uv[0, :, 1])
    at = np.array([np.interp(row, uv[0, order, 1], line[order, k]) for k in range(3)])
    ray = at - eye.centre_mm
    axis = line[-1] - line[0]
    tilt = abs(float(ray @ axis)) / (float(np.linalg.norm(ray)) * float(np.linalg.norm(axis)))
    half_height = package_radius_mm * tilt * focal_px / float(np.linalg.norm(ray))
    return end + int(np.ceil(half_height)) + SETTLE_ROWS


def _rows_needed(end: int, inset: int, height: int) -> int:
    """How many stub rows reach ``STUB_REACH`` of the package's known height beyond its end (index ``end``, the
    box's edge at ``inset``, its ``height``): the box's height, and as much again beyond each edge as the package's
    lines run on beyond this one."""
    return end + int(STUB_REACH * (height + 2 * max(end - inset, 0)))


def _stub(planes: Sequence[NDArray[np.float32]], first: int, outwards: int, limit: int, inset: int, height: int,
          band: tuple[int, int], package_uv: FloatArray, other_end: int | None = None
          ) -> tuple[NDArray[np.int64], int, NDArray[np.bool_], int | None] | None:
    """One stub's search: rows from ``first`` (``inset`` rows inside the box's edge) ``outwards`` (-1 up, +1 down)
    to ``STUB_REACH`` of the box's ``height`` beyond its edge, not past ``limit``, over columns ``band`` (x0, x1).
    Returns (rows, x0, step map, the index where the package's own lines (``package_uv``: its two generator lines
    in the eye's raw pixels, (2, n, 2)) end, or None where they hold nothing); None where fewer than MIN_RUN_ROWS
    rows fit.

    The rows reach beyond the package's end where it lies further out than the box's edge: a side pair's box may
    span only the package's middle rows (foreign c000 in the whole frame: 277 of its 640), and its tube then lasted
    to the edge of the search, which reads as another bobbin's package on the same peg. The reach is then
    ``STUB_REACH`` of the package's height as far as it is known (``_rows_needed``), the end being this eye's or,
    where it is given and further (``other_end``), the other's."""
    def rows_of(n: int) -> NDArray[np.int64]:
        stop = max(first - n, limit) if outwards < 0 else min(first + n, limit)
        return np.arange(first, stop, outwards, dtype=np.int64)

    def steps_of(rows: NDArray[np.int64]) -> NDArray[np.bool_]:
        grad = _gradient_band(planes, rows, *band)
        return _step_map(grad, _texture_level(grad))

    count = inset + int(STUB_REACH * height)
    rows = rows_of(count)
    if len(rows) < MIN_RUN_ROWS:
        return None
    steps = steps_of(rows)
    end = _package_end(steps, band[0], _columns_of(package_uv, rows))
    for _ in range(EXTENSIONS):
        known = max((v for v in (end, other_end) if v is not None), default=None)
        if known is None or len(rows) < count:  # (fewer rows than asked for: the image's edge is reached)
            break
        needed = _rows_needed(known, inset, height)
        if needed <= len(rows):
            break
        count = needed
        rows = rows_of(count)
        steps = steps_of(rows)
        end = _package_end(steps, band[0], _columns_of(package_uv, rows))
    return rows, band[0], steps, end


def find_core_tube(planes: tuple[Sequence[NDArray[np.float32]], Sequence[NDArray[np.float32]]],
                   packages: tuple[tuple[int, int, int, int], tuple[int, int, int, int]], calib: StereoCalibration,
                   axis_point_mm: FloatArray, axis_dir: FloatArray, package_radius_mm: float) -> TubeSearch:
    """Search the tube's radius about the package's axis (left camera frame) and fit its silhouette lines.

    ``planes``: each eye's float32 planes (grey first); ``packages``: each eye's raw package box (x, y, w, h).
    """
    eyes = calib.eyes()
    distance = float(np.linalg.norm(axis_point_mm))
    step_mm = 0.5 * distance / calib.rect.focal_px  # half a pixel of radius at the axis's distance
    radii = np.arange(RADIUS_RANGE[0] * package_radius_mm, RADIUS_RANGE[1] * package_radius_mm, step_mm)
    half = 2.0 * package_radius_mm + distance * 0.25  # generator lines long enough to cover the stub rows
    # Per eye and stub: the rows (walking outwards from the package), the band's first column, its step map and
    # how far into the rows the tube's run may start.
    package_lines = {e: _generators(axis_point_mm, axis_dir, np.array([package_radius_mm]), eyes[e].centre_mm,
                                    half, 64)[0][0] for e in (0, 1)}
    # ... and in each eye's raw pixels, projected once: every stub and its end allowance read them.
    package_uv = {e: eyes[e].project(package_lines[e].reshape(-1, 3)).reshape(2, -1, 2) for e in (0, 1)}

    def search(e: int, end: int, other_end: int | None = None
               ) -> tuple[NDArray[np.int64], int, NDArray[np.bool_], int | None] | None:
        x, y, w, h = packages[e]
        img_h, img_w = planes[e][0].shape
        inset = int(INSET * h)
        first, outwards, limit = (y + inset, -1, 1) if end == 0 else (y + h - inset, 1, img_h - 1)
        return _stub(planes[e], first, outwards, limit, inset, h, (max(x - 16, 1), min(x + w + 16, img_w - 1)),
                     package_uv[e], other_end)

    found = [(e, end, *stub, int(START_WITHIN * packages[e][3]) + SETTLE_ROWS)
             for e in (0, 1) for end in (0, 1) if (stub := search(e, end)) is not None]
    if not found:
        return TubeSearch(0.0, 0, None, "no rows above or below the package in either eye")
    # Where the package's own lines show where it ends, the tube must start there, not anywhere within the box's
    # allowance: a window's box may start well beyond the package (foreign c009's neighbour in the whole frame:
    # 21 rows), and brick joints 80-110 rows beyond its end held all four lines of a 31.8 mm "tube" for 24 rows.
    # Both eyes see the same end; the eye whose lines hold further shows it (a shadow or a background close in
    # tone breaks one eye's lines early: c000's left eye in the whole frame, 3 rows against the right eye's 57).
    # One of an eye's two tube lines must start there (``_end_allowance``); the other may show only later, where
    # the tube's edge is close in tone to what lies behind it (c009's right eye in its box grown by 30 %: 36 rows
    # after the first), within the box's allowance.
    seen = {end: max((s[5] for s in found if s[1] == end and s[5] is not None), default=None) for end in (0, 1)}
    stubs = []
    for e, end, rows, x0, steps, own_end, box_allowance in found:
        package_end = seen[end]
        h = packages[e][3]
        if (package_end is not None and package_end != own_end  # the other eye's lines run on further ...
                and _rows_needed(package_end, int(INSET * h), h) > len(rows)):  # ... than this eye's rows reach
            rows, x0, steps, _ = search(e, end, package_end) or (rows, x0, steps, None)
        at_end = box_allowance if package_end is None else _end_allowance(
            rows, package_end, package_lines[e], package_uv[e], eyes[e], package_radius_mm, calib.rect.focal_px)
        stubs.append((e, end, rows, x0, steps, (at_end, max(at_end, box_allowance))))
    search_end = {(e, end): int(rows[-1]) for e, end, rows, *_ in stubs}  # each stub's outermost row searched
    Picked = list[tuple[int, NDArray[np.int64], FloatArray, FloatArray]]

    def scores(candidates: FloatArray) -> tuple[int, float, Picked, bool]:
        """The first of ``candidates`` (R,) whose weakest line has the longest run: (run, radius, per eye its
        stub's rows and predicted columns). Both eyes' stub at the same end where one end holds
        ``MIN_RUN_ROWS`` in both; else, a stub hidden from one eye (the creel, the next bobbin), per eye the
        better end. The fourth element: whether the winning run lasts to its stub's outermost searched row (off
        the image, or to the reach). All radii in one array pass per stub."""
        held = np.zeros((2, 2, len(candidates)), np.int64)  # per eye and end (top, bottom): the run
        chosen: list[list[list[tuple[NDArray[np.int64], FloatArray, FloatArray] | None]]] = [
            [[None] * len(candidates) for _ in range(2)] for _ in range(2)]
        projected: dict[int, tuple[FloatArray, NDArray[np.bool_]]] = {}  # per eye: (R, 2, n, 2) and valid
        for e, end, rows, x0, steps, (at_end, start_within) in stubs:
            if e not in projected:
                gens, valid = _generators(axis_point_mm, axis_dir, candidates, eyes[e].centre_mm, half, 64)
                uv = eyes[e].project(gens.reshape(-1, 3)).reshape(len(candidates), 2, -1, 2)
                projected[e] = (uv, valid)
            uv, valid = projected[e]
            cols = _columns_of(uv, rows)  # (R, 2, rows)
            swap = cols[:, 0].mean(axis=1) > cols[:, 1].mean(axis=1)  # the left line first
            cols[swap] = cols[swap][:, ::-1]
            starts, lengths = _longest_runs(_hits(steps, x0, cols.reshape(-1, len(rows))), start_within)
            starts, ends = starts.reshape(-1, 2), (starts + lengths).reshape(-1, 2)
            first, last = starts.max(axis=1), ends.min(axis=1)
            held[e, end] = np.where(valid & (starts.min(axis=1) <= at_end), np.maximum(last - first, 0), 0)
            for i in np.flatnonzero(held[e, end] > 0):
                chosen[e][end][i] = (rows[first[i]:last[i]], cols[i, 0, first[i]:last[i]],
                                     cols[i, 1, first[i]:last[i]])
        # Both eyes see the same stub unless something hides it from one (the creel, the next bobbin): where
        # one end holds a run in both eyes it is that end's, else per eye the better end (foreign sample c004:
        # its side pair spans the package's middle rows only, and the right eye's "bottom stub" rows fell on
        # the yarn's texture lines, 10 mm off the tube the left eye read at the top).
        same = held.min(axis=0)  # (2 ends, R)
        same_end = np.argmax(same, axis=0)
        same_run = same.max(axis=0)
        per_eye_end = np.argmax(held, axis=1)  # (2 eyes, R)
        mixed_run = held.max(axis=1).min(axis=0)
        use_same = same_run >= MIN_RUN_ROWS
        run = np.where(use_same, same_run, mixed_run)
        k = int(np.argmax(run))
        end_l, end_r = ((int(same_end[k]), int(same_end[k])) if use_same[k]
                        else (int(per_eye_end[0, k]), int(per_eye_end[1, k])))
        picks = chosen[0][end_l][k], chosen[1][end_r][k]
        picked = [] if picks[0] is None or picks[1] is None else [(0, *picks[0]), (1, *picks[1])]
        runs_off = any(pick is not None and int(pick[0][-1]) == search_end[(e, end)]
                       for e, (pick, end) in enumerate(((picks[0], end_l), (picks[1], end_r))))
        return int(run[k]), float(candidates[k]), picked, runs_off

    # Coarse to fine: every 2 px of radius, then every half pixel around the best.
    best: tuple[int, float, Picked, bool] | None = scores(radii[::4]) if len(radii) else None
    if best is not None and best[0] >= MIN_RUN_ROWS and best[3]:
        # A tube's stub ends; lines that last to the edge of the search (the image's border, or the stub's
        # reach) may belong to something longer: the package of the bobbin below or above on the same peg. On
        # the project's renders at 430 mm that package was read as the core, 39-56 mm off (172 rows at 62 mm
        # against the tube's 31 at 23 mm; on one render the tube was hidden and the package was all there was).
        # It may also be the tube itself, cut by the image (foreign c008 in its box grown by 30 %: a core
        # 0.01 mm off is lost). The radii cannot tell which, and a wrong core is worse than none.
        return TubeSearch(best[1], best[0], None,
                          f"the longest run ({best[1]:.1f} mm, {best[0]} rows) lasts to the edge of the search: "
                          "another bobbin's package on the same peg, or a tube cut by the image; no core is read")
    if best is not None and best[0] > 0:
        fine = scores(best[1] + step_mm * np.arange(-4, 5))
        if fine[0] > best[0]:
            best = fine
    if best is None or best[0] < MIN_RUN_ROWS:
        run = 0 if best is None else best[0]
        return TubeSearch(0.0 if best is None else best[1], run, None,
                          f"no radius about the axis puts a step on all four tube lines for {MIN_RUN_ROWS} rows "
                          f"(best {run} rows)")
    rows_held, radius, picked, _ = best
    sils: list[Silhouette] = []
    for e, rows, left_c, right_c in picked:
        order = np.argsort(rows)
        sil = measure_silhouette(planes[e], rows[order], left_c[order], right_c[order], eyes[e],
                                 min_points=min(MIN_RUN_ROWS, len(rows)), outline_px=AIM_PX, shaded=False)
        if sil is None:
            return TubeSearch(radius, rows_held, None, f"{('left', 'right')[e]} eye: the tube's lines do not fit")
        sils.append(sil)
    return TubeSearch(radius, rows_held, (sils[0], sils[1]),
                      f"tube lines fit at about {radius:.1f} mm on {rows_held} rows")
