"""Compiled inner loops of the silhouette edge search (issue 11): numba, ``cache=True``.

Why compiled, and why these: a bobbin's edge search makes 30-40 calls of ``edges.find_edge_points``, each a
few dozen numpy operations on arrays of a few hundred elements, so the time goes to call overhead, not
arithmetic (docs/measurement.md, "Speed"). Three loops carry it and compile to plain loops one to one:

- ``row_profiles``: the [1, 2, 1] row mean of three image rows over each row's window, in the image's
  float32 as numpy computes it, then float64 (``edges._profiles``);
- ``ransac_votes``: per RANSAC trial, how many rows hold a candidate within the inlier distance of the trial's
  line (``edges._coherent_steps``; the trials' random pairs are drawn by numpy's generator outside, so the
  choice is the one the numpy version made);
- ``level_crossings``: the blurred-step model's sub-pixel crossing (``edges._level_crossings``).

And ``median``: ``np.median`` of a 1-D array costs 30-50 us of dispatch whatever its length, and a bobbin
asks for about 250 of them (line fits, RANSAC thresholds, straightness probes). For the side-pair localiser
(``sides``, ``side_pairs``), which runs once per try of a box where no closed cell stands: ``end_closures``
(the end-face curve search, thousands per box, on a map's ``end_tables``), ``kept_sides`` (the choice among a map's
candidate lines, with the near-coincidence test against every side kept), ``sheared_side_by_side`` and
``longest_runs`` (every slope's sheared map side by side, and per column the longest run of rows on the line:
numpy needed a gather and five passes over a (rows, 41 x columns) array for them). For the core tube:
``curve_columns`` (its candidate lines on each stub row) and ``bridged_runs`` (each line's longest run of steps).

Each computes exactly what the numpy code it replaced did, in the same order of operations (the tests
compare them on random input). The first call on a machine compiles them (5-7 s in all; ``warm_up``, and
``app/kernel_cache.py``, which shares one compile between processes), and the on-disk cache makes it a load of
0.3 s after that (docs/benchmarks.md). Small helpers are ``inline="always"``: compiled as separate functions
they were typed once per literal argument (four versions of ``_extrapolated``), which made ``level_crossings``
the slowest to compile.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@njit(cache=True)
def row_profiles(img: NDArray[np.float32], rows: NDArray[np.int64], starts: NDArray[np.int64], length: int,
                 reverse: bool) -> FloatArray:
    """(len(rows), length) profiles from ``starts`` (columns clipped to the image), each the [1, 2, 1] mean
    of the row and its neighbours (rows clipped too); reversed along the window where ``reverse``."""
    h, w = img.shape
    n = len(rows)
    out = np.empty((n, length))
    two = np.float32(2.0)
    for k in range(n):
        r = rows[k]
        up, dn = min(max(r - 1, 0), h - 1), min(max(r + 1, 0), h - 1)
        for i in range(length):
            c = min(max(starts[k] + i, 0), w - 1)
            s = img[up, c] + two * img[r, c] + img[dn, c]  # float32, as numpy adds float32 planes
            out[k, length - 1 - i if reverse else i] = np.float64(s) / 4.0
    return out


@njit(cache=True)
def ransac_votes(cx: FloatArray, cy: FloatArray, ci: NDArray[np.int64], a: NDArray[np.int64],
                 b: NDArray[np.int64], n_rows: int, inlier_px: float) -> tuple[NDArray[np.int64], FloatArray]:
    """Per trial (pairs ``a``, ``b`` of candidate indices): the rows (of ``n_rows``; candidate k on row
    ``ci[k]``) with a candidate within ``inlier_px`` of the line through the pair, -1 where the pair is
    not a line (rows less than a pixel apart); and each trial's slope."""
    trials = len(a)
    score = np.full(trials, -1, np.int64)
    slope = np.zeros(trials)
    seen = np.full(n_rows, -1, np.int64)  # the last trial that counted each row
    for t in range(trials):
        dy = cy[b[t]] - cy[a[t]]
        if not abs(dy) > 1.0:
            continue
        s = (cx[b[t]] - cx[a[t]]) / dy
        slope[t] = s
        x0, y0 = cx[a[t]], cy[a[t]]
        count = 0
        for k in range(len(cx)):
            if abs(x0 + s * (cy[k] - y0) - cx[k]) <= inlier_px and seen[ci[k]] != t:
                seen[ci[k]] = t
                count += 1
        score[t] = count
    return score, slope


@njit(inline="always")  # compiled into its callers, not on its own
def _linear(level: float) -> float:
    """``tone.linear_light`` of one level."""
    c = min(max(level / 255.0, 0.0), 1.0)
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


@njit(inline="always")  # compiled into its callers, not on its own
def _extrapolated(values: FloatArray, k: int, centre: int, sign: int, offsets: NDArray[np.int64]) -> float:
    """The plateau trend from samples ``offsets`` px to the ``sign`` side of ``centre``, at the centre."""
    length = values.shape[1]
    m = len(offsets)
    total = 0.0
    for j in range(m):
        total += values[k, min(max(centre + sign * offsets[j], 0), length - 1)]
    first = values[k, min(max(centre + sign * offsets[0], 0), length - 1)]
    last = values[k, min(max(centre + sign * offsets[m - 1], 0), length - 1)]
    span = float(offsets[m - 1] - offsets[0])
    mean_off = 0.0
    for j in range(m):
        mean_off += offsets[j]
    return total / m - (last - first) / span * (mean_off / m)


@njit(inline="always")  # compiled into its callers, not on its own
def _crossing(lin: FloatArray, k: int, c0: int, offsets: NDArray[np.int64], reach: int) -> float:
    """Where row ``k`` of the linear profiles crosses the mean of its two plateau trends sampled about ``c0``:
    the crossing nearest ``c0`` within ``reach`` px, or NaN."""
    length = lin.shape[1]
    mid = 0.5 * (_extrapolated(lin, k, c0, -1, offsets) + _extrapolated(lin, k, c0, 1, offsets))
    best, found = np.inf, np.nan
    for d in range(-reach, reach):
        a = min(max(c0 + d, 0), length - 2)
        pa, pb = lin[k, a] - mid, lin[k, a + 1] - mid
        if pa * pb <= 0 and pa != pb:
            p = a + pa / (pa - pb)
            if abs(p - c0) < best:
                found, best = p, abs(p - c0)
    return found


@njit(cache=True)
def level_crossings(prof: FloatArray, centre: NDArray[np.int64], offsets: NDArray[np.int64], reach: int,
                    passes: int) -> tuple[FloatArray, FloatArray]:
    """``edges._level_crossings``: per profile, the sub-pixel position of the blurred step nearest ``centre``
    (NaN where no crossing lies within ``reach`` px) and the step height in levels. With ``passes`` > 1 the
    plateaus are sampled again about the crossing found, until it stays on the same pixel."""
    n, length = prof.shape
    # Linear light only where the model looks: within offsets[-1] + reach px of each row's centre (re-centring
    # moves it by 1, the plateau samples lie ``offsets`` beyond that, the crossings within ``reach``; 6 px for
    # the default 2-4, 2 and one pass), further where later passes may move it. The power is most of the cost.
    window = offsets[len(offsets) - 1] + reach * passes
    lin = np.empty_like(prof)
    for k in range(n):
        for i in range(max(centre[k] - window, 0), min(centre[k] + window + 1, length)):
            lin[k, i] = _linear(prof[k, i])
    pos = np.full(n, np.nan)
    height = np.empty(n)
    for k in range(n):
        # Re-centre on the steepest point of the linear profile among the three around the given one.
        best_c, best_s = 0, -1.0
        for d in range(-1, 2):
            c = min(max(centre[k] + d, 1), length - 2)
            s = abs(lin[k, c + 1] - lin[k, c - 1])
            if s > best_s:
                best_c, best_s = c, s
        c0 = best_c
        for it in range(passes):
            found = _crossing(lin, k, c0, offsets, reach)
            pos[k] = found
            height[k] = _extrapolated(prof, k, c0, 1, offsets) - _extrapolated(prof, k, c0, -1, offsets)
            if it + 1 == passes or not np.isfinite(found):
                break
            moved = min(max(int(np.floor(found + 0.5)), 1), length - 2)
            if moved == c0 or abs(moved - centre[k]) > reach * passes:
                break
            c0 = moved
    return pos, height


@njit(inline="always")  # compiled into its callers, not on its own
def _select(work: FloatArray, k: int) -> float:
    """Reorders ``work`` in place until ``work[k]`` holds its k-th smallest value, everything before it no larger
    (Hoare's quickselect), and returns that value."""
    lo, hi = 0, len(work) - 1
    while lo < hi:
        pivot = work[(lo + hi) // 2]
        i, j = lo, hi
        while i <= j:
            while work[i] < pivot:
                i += 1
            while work[j] > pivot:
                j -= 1
            if i <= j:
                work[i], work[j] = work[j], work[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            break
    return work[k]


@njit(cache=True)
def _median(values: FloatArray) -> float:
    """numpy's median of a non-empty 1-D array, selected rather than sorted. Written out, not ``np.median``:
    numba's ``np.median`` alone took 1.4-1.6 s to compile on a new install, this 0.5-0.8 s (docs/benchmarks.md)."""
    n = len(values)
    for i in range(n):
        if values[i] != values[i]:  # NaN: numpy's median is NaN
            return np.nan
    work = np.empty(n)
    for i in range(n):
        work[i] = values[i]
    half = n // 2
    upper = _select(work, half)
    if n % 2 == 1:
        return upper
    lower = work[0]  # the largest of the values before the middle one: the other middle value
    for i in range(1, half):
        lower = max(lower, work[i])
    return (lower + upper) / 2  # numpy's mean of the two: their sum over two


def median(values: NDArray[np.generic]) -> float:
    """``np.median`` of an array's values, compiled (the middle value, or the mean of the two middle ones:
    exactly numpy's). NaN where any value is NaN or there is none, as numpy (without its warning)."""
    flat = np.ascontiguousarray(values, np.float64).ravel()
    return float(_median(flat)) if len(flat) else float("nan")


@njit(cache=True)
def end_tables(along: NDArray[np.float32], factor: float) -> tuple[NDArray[np.uint8], NDArray[np.int64]]:
    """The step map ``along`` (H, W) as ``end_closures`` reads it: where a step within a row of each pixel reaches
    ``factor`` (the steps dilated by one row, (H, W)), and the steps' running count ((H + 1, W + 1), a summed-area
    table: the steps in any box in four reads). Made once per map; a box's side search then asks thousands of end
    faces of it."""
    h, w = along.shape
    near = np.zeros((h, w), np.uint8)
    counts = np.zeros((h + 1, w + 1), np.int64)
    for i in range(h):
        for c in range(w):
            hit = along[i, c] >= factor
            counts[i + 1, c + 1] = counts[i, c + 1] + counts[i + 1, c] - counts[i, c] + hit
            if hit:
                near[i, c] = 1
                if i > 0:
                    near[i - 1, c] = 1
                if i + 1 < h:
                    near[i + 1, c] = 1
    return near, counts


@njit(inline="always")  # compiled into its callers, not on its own
def _end_closure(near: NDArray[np.uint8], counts: NDArray[np.int64], xl: float, xr: float, y_end: int,
                 reach: float) -> float:
    h, w = near.shape
    width = xr - xl
    if width < 4:
        return 0.0
    lo, hi = max(int(np.ceil(xl + 0.1 * width)), 0), min(int(np.floor(xr - 0.1 * width)), w - 1)
    n = hi - lo + 1
    if n < 3:
        return 0.0
    r0, r1 = max(int(y_end - reach * width), 0), min(int(y_end + reach * width) + 1, h)
    if r1 <= r0:
        return 0.0
    steps = counts[r1, hi + 1] - counts[r0, hi + 1] - counts[r1, lo] + counts[r0, lo]
    density = steps / ((r1 - r0) * n)
    centre, half = 0.5 * (xl + xr), 0.5 * width
    bulge = np.empty(n)
    for j in range(n):
        t = (lo + j - centre) / half
        bulge[j] = np.sqrt(min(max(1.0 - t * t, 0.0), 1.0))
    best = 0
    for k in range(int(np.ceil(reach * width + 1.0))):  # heights 0, 1, ... below reach x width + 1 (np.arange's)
        for sign in (1.0, -1.0):
            count = 0
            for j in range(n):
                r = np.rint(y_end + (sign * k) * bulge[j])
                if 0 <= r < h:
                    count += near[int(r), lo + j]  # the curve meets a step within a row of it
            best = max(best, count)
    density = min(3.0 * density, 0.9)  # a dilated curve meets about three times the point density
    return max(0.0, (best / n - density) / (1.0 - density))


@njit(cache=True)
def end_closures(near: NDArray[np.uint8], counts: NDArray[np.int64], xl: FloatArray, xr: FloatArray,
                 y_end: NDArray[np.int64], reach: float) -> FloatArray:
    """``side_pairs._end_closures`` of the pairs whose sides stand at columns ``xl[k]`` and ``xr[k]`` on row
    ``y_end[k]``, from a map's ``end_tables``: the best end-face curve's share of columns with a step within a
    row of it, against the steps' own density around the end."""
    out = np.empty(len(xl))
    for k in range(len(xl)):
        out[k] = _end_closure(near, counts, xl[k], xr[k], y_end[k], reach)
    return out


@njit(cache=True)
def kept_sides(wide: NDArray[np.bool_], slopes: FloatArray, x_c: FloatArray, y0s: NDArray[np.int64],
               y1s: NDArray[np.int64], yc: float, min_length: int, max_sides: int
               ) -> tuple[NDArray[np.int64], FloatArray, FloatArray]:
    """``sides.find_sides``'s choice among its candidate lines (longest first): the indices of the lines kept,
    their support and their x at their middle row. A line is kept where at least ``min_length`` of its rows
    lie in the image, 60 % of those hold a step point, and it does not nearly coincide with a kept one
    (within 2 px at both ends of their common rows, which cover half of the shorter)."""
    w = wide.shape[1]
    keep = np.empty(max_sides, np.int64)
    support = np.empty(max_sides)
    x_mid = np.empty(max_sides)
    k_mid = np.empty(max_sides)
    count = 0
    for c in range(len(slopes)):
        if count >= max_sides:
            break
        inside, on = 0, 0
        for y in range(y0s[c], y1s[c] + 1):
            xi = np.rint(x_c[c] + slopes[c] * (y - yc))
            if 0 <= xi < w:
                inside += 1
                on += wide[y, int(xi)]
        if inside < min_length:
            continue
        s = on / inside
        if s < 0.6:
            continue
        coincides = False
        for k in range(count):
            i = keep[k]
            lo, hi = max(float(y0s[i]), y0s[c]), min(float(y1s[i]), y1s[c])
            if hi - lo < 0.5 * min(float(y1s[i] - y0s[i] + 1), y1s[c] - y0s[c] + 1):
                continue
            if abs(x_mid[k] + slopes[i] * (lo - k_mid[k]) - (x_c[c] + slopes[c] * (lo - yc))) <= 2.0 and \
                    abs(x_mid[k] + slopes[i] * (hi - k_mid[k]) - (x_c[c] + slopes[c] * (hi - yc))) <= 2.0:
                coincides = True
                break
        if coincides:
            continue
        keep[count], support[count] = c, s
        k_mid[count] = 0.5 * (y0s[c] + y1s[c])
        x_mid[count] = x_c[c] + slopes[c] * (0.5 * (y0s[c] + y1s[c]) - yc)
        count += 1
    return keep[:count], support[:count], x_mid[:count]


@njit(cache=True)
def longest_runs(filled: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Per column of ``filled`` (H, W): (length, last row) of the longest run of True, the first such run where
    several are as long; (0, 0) for a column without one. Rows outer, so that the array is read in memory
    order."""
    h, w = filled.shape
    length = np.zeros(w, np.int64)
    end = np.zeros(w, np.int64)
    run = np.zeros(w, np.int64)
    for r in range(h):
        for c in range(w):
            if filled[r, c]:
                run[c] += 1
                if run[c] > length[c]:
                    length[c] = run[c]
                    end[c] = r
            else:
                run[c] = 0
    return length, end


@njit(cache=True)
def bridged_runs(hits: NDArray[np.bool_], start_within: int, gap: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Per row of ``hits`` (R, N): (start, length) of its longest run of hits, misses bridged where the hits either
    side lie at most ``gap`` + 1 apart, among the runs that start at or before ``start_within``; the first of
    equally long runs; (0, 0) where there is none (``core_tube._longest_runs``, which scores every candidate
    radius of the core tube: numpy needed two accumulations and six passes over the (R, N) array)."""
    r, n = hits.shape
    starts = np.zeros(r, np.int64)
    lengths = np.zeros(r, np.int64)
    after = np.empty(n, np.int64)
    for k in range(r):
        nxt = 2 * n + gap + 2  # no hit after: never bridged
        for i in range(n - 1, -1, -1):
            if hits[k, i]:
                nxt = i
            after[i] = nxt
        before = -n - gap - 2  # no hit before: never bridged
        run_start = -1
        for i in range(n + 1):
            filled = False
            if i < n:
                if hits[k, i]:
                    before = i
                filled = hits[k, i] or after[i] - before <= gap + 1
            if filled:
                if run_start < 0:
                    run_start = i
            elif run_start >= 0:  # a run ended at i - 1
                if run_start <= start_within and i - run_start > lengths[k]:
                    starts[k], lengths[k] = run_start, i - run_start
                run_start = -1
    return starts, lengths


@njit(cache=True)
def sheared_side_by_side(image: NDArray[np.float32], shift: NDArray[np.int64]) -> NDArray[np.float32]:
    """(H, S x W): for each of S shears (``shift``: (S, H) columns per row), ``image`` (H, W) with row y moved left
    by ``shift[s, y]``, 0 where that reaches past the image; shear s in columns s W .. (s + 1) W - 1."""
    h, w = image.shape
    n = shift.shape[0]
    out = np.zeros((h, n * w), np.float32)
    for y in range(h):
        for k in range(n):
            d = shift[k, y]
            for x in range(max(0, -d), min(w, w - d)):
                out[y, k * w + x] = image[y, x + d]
    return out


@njit(inline="always")  # compiled into its callers, not on its own
def _interp(x: float, xp: FloatArray, fp: FloatArray) -> float:
    """``np.interp(x, xp, fp)`` for increasing ``xp``, as numpy computes it (its compiled_interp): the ends held,
    an exact sample taken as it is, else the segment's slope times the offset from its first sample."""
    n = len(xp)
    if x < xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:  # xp[lo] <= x < xp[hi]
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    if xp[lo] == x:
        return fp[lo]
    slope = (fp[lo + 1] - fp[lo]) / (xp[lo + 1] - xp[lo])
    out = slope * (x - xp[lo]) + fp[lo]
    if np.isnan(out):
        out = slope * (x - xp[lo + 1]) + fp[lo + 1]
        if np.isnan(out) and fp[lo] == fp[lo + 1]:
            out = fp[lo]
    return out


@njit(cache=True)
def curve_columns(xp: FloatArray, fp: FloatArray, rows: FloatArray) -> FloatArray:
    """(M, len(rows)): ``np.interp(rows, xp[m], fp[m])`` for each of M curves, ``xp`` (M, n) increasing (a projected
    curve's rows, sorted) and ``fp`` (M, n) its columns. The core tube search asks it for two lines of every
    candidate radius on every stub: 400 calls of numpy a bobbin. (The sort stays numpy's, outside: numba's argsort
    alone took 3 s to compile.)"""
    out = np.empty((xp.shape[0], len(rows)))
    for m in range(xp.shape[0]):
        for i in range(len(rows)):
            out[m, i] = _interp(rows[i], xp[m], fp[m])
    return out


def warm_up_edges() -> None:
    """Compile (or load) the kernels every measurement uses, with the argument types it passes: the edge search,
    the medians of the line fits and the core tube's generator lines."""
    img = np.zeros((8, 8), np.float32)
    idx = np.arange(4, dtype=np.int64)
    row_profiles(img, idx, idx, 8, False)
    level_crossings(np.linspace(0.0, 255.0, 32).reshape(2, 16), np.full(2, 8, np.int64), np.array([2, 3, 4], np.int64),
                    2, 1)
    ransac_votes(np.zeros(4), np.arange(4.0), idx, idx[:2], idx[2:], 4, 2.0)
    median(np.arange(5.0))
    curve_columns(np.zeros((1, 4)), np.zeros((1, 4)), np.arange(3.0))
    bridged_runs(np.zeros((2, 4), np.bool_), 4, 3)


def warm_up_side_pairs() -> None:
    """Compile (or load) the side-pair localiser's kernels: only a box where no closed cell stands needs them."""
    img = np.zeros((8, 8), np.float32)
    near, counts = end_tables(img, 2.5)
    end_closures(near, counts, np.ones(1), np.full(1, 7.0), np.full(1, 4, np.int64), 0.45)
    kept_sides(img > 0, np.zeros(2), np.ones(2), np.zeros(2, np.int64), np.full(2, 7, np.int64), 3.5, 4, 60)
    longest_runs(img > 0)
    sheared_side_by_side(img, np.zeros((2, 8), np.int64))


WARM_UP_STAGES: dict[str, Callable[[], None]] = {"edges": warm_up_edges, "side_pairs": warm_up_side_pairs}
"""In the order a first start needs them: a station of bobbins that stand in closed cells measures once
``edges`` is done, while ``side_pairs`` still compiles (app/kernel_cache.py)."""


def warm_up() -> None:
    """Compile (or load from the on-disk cache) every kernel, so that the first measurement does not wait for it:
    5-7 s on a machine that never ran them, 0.3 s after (docs/benchmarks.md)."""
    for stage in WARM_UP_STAGES.values():
        stage()
