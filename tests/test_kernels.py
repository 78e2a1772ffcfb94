"""The compiled edge-search loops (app/core/vision/kernels.py) against the numpy expressions they replaced.

The numpy versions below are the ones ``edges`` used before issue 11, kept here as the oracle: the kernels
must give the same numbers (to a few ulp: numpy's vectorised power and numba's libm may differ in the
last bit) on random profiles, steps and candidate sets.
"""

from __future__ import annotations

import numpy as np
import pytest

from app.core.vision.kernels import level_crossings, ransac_votes, row_profiles
from app.core.vision.tone import linear_light

OFFSETS = np.array([2, 3, 4], np.int64)


def _numpy_profiles(img: np.ndarray, rows: np.ndarray, starts: np.ndarray, length: int) -> np.ndarray:
    h, w = img.shape
    cols = np.clip(starts[:, None] + np.arange(length)[None, :], 0, w - 1)
    up = np.clip(rows - 1, 0, h - 1)[:, None]
    dn = np.clip(rows + 1, 0, h - 1)[:, None]
    r = rows[:, None]
    return (img[up, cols] + 2.0 * img[r, cols] + img[dn, cols]).astype(np.float64) / 4.0


def _numpy_crossings(prof: np.ndarray, centre: np.ndarray, offsets: np.ndarray = OFFSETS, reach: int = 2
                     ) -> tuple[np.ndarray, np.ndarray]:
    n, length = prof.shape
    idx = np.arange(n)
    offs = offsets.astype(float)

    def extrapolated(values: np.ndarray, sign: int) -> np.ndarray:
        cols = np.clip(centre[:, None] + sign * offs[None, :].astype(np.int64), 0, length - 1)
        vals = values[idx[:, None], cols]
        slope = (vals[:, -1] - vals[:, 0]) / (offs[-1] - offs[0])
        return vals.mean(axis=1) - slope * offs.mean()

    lin = linear_light(prof)
    near = np.clip(centre[:, None] + np.arange(-1, 2)[None, :], 1, length - 2)
    slope_lin = np.abs(lin[idx[:, None], near + 1] - lin[idx[:, None], near - 1])
    centre = near[idx, np.argmax(slope_lin, axis=1)]
    mid = 0.5 * (extrapolated(lin, -1) + extrapolated(lin, 1))
    pos, best = np.full(n, np.nan), np.full(n, np.inf)
    for k in range(-reach, reach):
        a = np.clip(centre + k, 0, length - 2)
        pa, pb = lin[idx, a] - mid, lin[idx, a + 1] - mid
        crosses = (pa * pb <= 0) & (pa != pb)
        p = a + np.where(crosses, pa / np.where(pa != pb, pa - pb, 1.0), 0.0)
        dist = np.abs(p - centre)
        take = crosses & (dist < best)
        pos[take], best[take] = p[take], dist[take]
    return pos, extrapolated(prof, 1) - extrapolated(prof, -1)


def _numpy_votes(cx, cy, ci, a, b, n, inlier):  # type: ignore[no-untyped-def]
    dy = cy[b] - cy[a]
    ok = np.abs(dy) > 1.0
    slope = np.where(ok, (cx[b] - cx[a]) / np.where(ok, dy, 1.0), 0.0)
    pred = cx[a][:, None] + slope[:, None] * (cy[None, :] - cy[a][:, None])
    near = np.abs(pred - cx[None, :]) <= inlier
    votes = np.zeros((len(a), n), bool)
    t_idx, c_idx = np.nonzero(near)
    votes[t_idx, ci[c_idx]] = True
    return np.where(ok, votes.sum(axis=1), -1), slope


def test_row_profiles_are_the_numpy_row_means_reversed_on_request() -> None:
    rng = np.random.default_rng(1)
    img = rng.uniform(0, 255, (60, 80)).astype(np.float32)
    rows = rng.integers(0, 60, 40).astype(np.int64)
    rows[:2] = (0, 59)  # the clipped neighbours at the image's top and bottom
    starts = rng.integers(-10, 75, 40).astype(np.int64)  # windows running past either border
    expected = _numpy_profiles(img, rows, starts, 23)
    assert np.array_equal(row_profiles(img, rows, starts, 23, False), expected)
    assert np.array_equal(row_profiles(img, rows, starts, 23, True), expected[:, ::-1])


def test_level_crossings_are_the_numpy_step_model() -> None:
    rng = np.random.default_rng(2)
    n, length = 200, 40
    x = np.arange(length)[None, :]
    edge = rng.uniform(8, 32, (n, 1))
    low, high = rng.uniform(10, 120, (n, 1)), rng.uniform(130, 250, (n, 1))
    blur = rng.uniform(0.5, 2.0, (n, 1))
    prof = low + (high - low) / (1 + np.exp(-(x - edge) / blur)) + rng.normal(0, 2.0, (n, length))
    centre = np.clip(np.round(edge[:, 0]).astype(np.int64) + rng.integers(-2, 3, n), 0, length - 1)
    centre[:3] = (0, length - 1, 1)  # at the window's ends
    pos, height = level_crossings(prof, centre, OFFSETS, 2, 1)
    want_pos, want_height = _numpy_crossings(prof, centre)
    assert np.array_equal(np.isnan(pos), np.isnan(want_pos))
    assert np.isfinite(pos).sum() > 150  # most rows hold a crossing: the comparison is not of NaNs
    np.testing.assert_allclose(pos[np.isfinite(pos)], want_pos[np.isfinite(want_pos)], rtol=0, atol=1e-9)
    np.testing.assert_allclose(height, want_height, rtol=0, atol=1e-9)


def test_level_crossings_of_wide_steps_are_the_numpy_step_model() -> None:
    """The samples moved out for a smeared step (``edges.wide_offsets``) and the crossing searched as far; one
    pass, as the numpy model has (the passes about the crossing found: tests/test_edges.py)."""
    rng = np.random.default_rng(4)
    n, length = 200, 48
    x = np.arange(length)[None, :]
    edge = rng.uniform(12, 36, (n, 1))
    low, high = rng.uniform(10, 120, (n, 1)), rng.uniform(130, 250, (n, 1))
    prof = low + (high - low) * np.clip((x - edge) / 6.0 + 0.5, 0, 1) + rng.normal(0, 1.0, (n, length))
    centre = np.clip(np.round(edge[:, 0]).astype(np.int64) + rng.integers(-2, 3, n), 0, length - 1)
    offsets = np.array([5, 6, 7], np.int64)
    pos, height = level_crossings(prof, centre, offsets, 5, 1)
    want_pos, want_height = _numpy_crossings(prof, centre, offsets, 5)
    assert np.array_equal(np.isnan(pos), np.isnan(want_pos))
    assert np.isfinite(pos).sum() > 150
    np.testing.assert_allclose(pos[np.isfinite(pos)], want_pos[np.isfinite(want_pos)], rtol=0, atol=1e-9)
    np.testing.assert_allclose(height, want_height, rtol=0, atol=1e-9)


def test_ransac_votes_count_rows_not_candidates() -> None:
    rng = np.random.default_rng(3)
    n = 120
    rows = np.repeat(np.arange(n), 4)
    cx = np.where(rng.random(len(rows)) < 0.4, 50.0 + 0.02 * rows, rng.uniform(0, 100, len(rows)))
    cx[::4] = 50.0 + 0.02 * rows[::4] + 0.5  # two candidates of some rows near the line: the row counts once
    cy = rows.astype(float)
    a, b = rng.integers(0, len(cx), 300), rng.integers(0, len(cx), 300)
    b[:5] = a[:5]  # degenerate pairs
    score, slope = ransac_votes(cx, cy, rows.astype(np.int64), a, b, n, 2.0)
    want_score, want_slope = _numpy_votes(cx, cy, rows, a, b, n, 2.0)
    assert np.array_equal(score, want_score)
    assert np.array_equal(slope, want_slope)
    assert score.max() > 0.9 * n and np.all(score[:5] == -1)


def test_warm_up_compiles_the_signatures_the_edge_search_uses() -> None:
    """The worker warms the kernels up while its camera opens; a variant compiled only at the first
    measurement (another dtype or layout) would put the compile back on the first reading's time."""
    from app.core.vision import kernels
    from app.core.vision.edges import find_edge_points, fit_edge_line

    kernels.warm_up()
    image = np.full((120, 160), 60.0, np.float32)
    image[:, 80:] = 200.0
    rows = np.arange(10, 110, dtype=np.int64)
    edge = find_edge_points(image, rows, np.full(len(rows), 78.0), "right", scan_out_px=24)  # RANSAC pass
    assert abs(float(np.median(edge.x)) - 79.5) < 0.5
    assert find_edge_points(image, rows, edge.x, "right").x.size > 90  # refine pass
    assert fit_edge_line(edge.x, edge.y, contrast=edge.contrast) is not None  # the medians
    from app.core.vision.side_pairs import locate_pairs

    pattern = np.zeros((240, 320, 3), np.uint8)
    pattern[40:200, 100:220] = 200  # a box: its sides and end faces
    locate_pairs(pattern)
    for kernel in (kernels.row_profiles, kernels.ransac_votes, kernels.level_crossings, kernels._median,
                   kernels.end_tables, kernels.end_closures, kernels.kept_sides, kernels.longest_runs,
                   kernels.sheared_side_by_side, kernels.bridged_runs):
        assert len(kernel.signatures) == 1, (kernel, kernel.signatures)


def _numpy_end_closure(along: np.ndarray, xl: float, xr: float, y_end: int, factor: float, reach: float) -> float:
    import cv2

    h, w = along.shape
    width = xr - xl
    if width < 4:
        return 0.0
    cols = np.arange(int(np.ceil(xl + 0.1 * width)), int(np.floor(xr - 0.1 * width)) + 1)
    cols = cols[(cols >= 0) & (cols < w)]
    if len(cols) < 3:
        return 0.0
    t = (cols - 0.5 * (xl + xr)) / (0.5 * width)
    bulge = np.sqrt(np.clip(1.0 - t * t, 0.0, 1.0))
    hits = along[:, cols] >= factor
    density = float(hits[max(int(y_end - reach * width), 0):int(y_end + reach * width) + 1].mean())
    hits = cv2.dilate(hits.astype(np.uint8), np.ones((3, 1), np.uint8)).astype(bool)
    b = np.arange(0.0, reach * width + 1.0, 1.0)
    rows = np.round(y_end + np.concatenate([b, -b])[:, None] * bulge[None, :]).astype(np.int64)
    ok = (rows >= 0) & (rows < h)
    on = hits[np.clip(rows, 0, h - 1), np.arange(len(cols))[None, :]] & ok
    best = float(on.sum(axis=1).max()) / len(cols)
    density = min(3.0 * density, 0.9)
    return max(0.0, (best - density) / (1.0 - density))


def test_end_closure_is_the_numpy_curve_search() -> None:
    """Random step maps with an end face drawn in, ends near the map's top and bottom and pairs running
    past its sides."""
    from app.core.vision.kernels import end_closures, end_tables

    def end_closure(along: np.ndarray, xl: float, xr: float, y_end: int, factor: float, reach: float) -> float:
        return float(end_closures(*end_tables(along, factor), np.array([xl]), np.array([xr]),
                                  np.array([y_end], np.int64), reach)[0])

    rng = np.random.default_rng(4)
    for _ in range(60):
        h, w = 90, 70
        along = (rng.random((h, w)) < rng.uniform(0.02, 0.2)).astype(np.float32) * 3.0
        xl, xr = rng.uniform(-10, 40), rng.uniform(20, 80)
        y_end = int(rng.integers(0, h))
        cols = np.arange(max(int(xl), 0), min(int(xr), w - 1))
        if len(cols):  # an end face: the curve y_end - 0.2 width sqrt(1 - t^2)
            t = (cols - 0.5 * (xl + xr)) / max(0.5 * (xr - xl), 1e-3)
            rows = np.round(y_end - 0.2 * (xr - xl) * np.sqrt(np.clip(1 - t * t, 0, 1))).astype(int)
            ok = (rows >= 0) & (rows < h)
            along[rows[ok], cols[ok]] = 4.0
        want = _numpy_end_closure(along, xl, xr, y_end, 2.5, 0.45)
        assert end_closure(along, xl, xr, y_end, 2.5, 0.45) == want


def _numpy_kept_sides(wide, cand, yc, min_length, max_sides):  # type: ignore[no-untyped-def]
    """The loop ``sides.find_sides`` ran before issue 11, on candidates (slope, x at yc, y0, y1)."""
    w = wide.shape[1]
    out, kept = [], []
    for slope, x_c, y0, y1 in cand:
        y0, y1 = int(y0), int(y1)
        if len(out) >= max_sides:
            break
        rows = np.arange(y0, y1 + 1)
        xi = np.round(x_c + slope * (rows - yc)).astype(np.int64)
        inside = (xi >= 0) & (xi < w)
        if inside.sum() < min_length:
            continue
        support = float(wide[rows[inside], xi[inside]].mean())
        if support < 0.6:
            continue
        if kept:
            k = np.array(kept)
            k_slope, k_x, k_ymid, k_y0, k_y1 = k.T
            lo, hi = np.maximum(k_y0, y0), np.minimum(k_y1, y1)
            shared = hi - lo >= 0.5 * np.minimum(k_y1 - k_y0 + 1, y1 - y0 + 1)
            near_lo = np.abs(k_x + k_slope * (lo - k_ymid) - (x_c + slope * (lo - yc))) <= 2.0
            near_hi = np.abs(k_x + k_slope * (hi - k_ymid) - (x_c + slope * (hi - yc))) <= 2.0
            if np.any(shared & near_lo & near_hi):
                continue
        x_mid = float(x_c + slope * (0.5 * (y0 + y1) - yc))
        out.append((slope, x_mid, y0, y1, support))
        kept.append((slope, x_mid, 0.5 * (y0 + y1), y0, y1))
    return out


def test_kept_sides_are_the_numpy_choice() -> None:
    """Candidate lines over a map of a few true sides and scattered points: the same lines kept, in order,
    with the same support, the cap on the count included."""
    from app.core.vision.kernels import kept_sides

    rng = np.random.default_rng(5)
    h, w = 120, 90
    wide = rng.random((h, w)) < 0.15
    for x0, slope in ((20.0, 0.05), (60.0, -0.03), (75.0, 0.0)):
        rows = np.arange(10, 110)
        wide[rows, np.round(x0 + slope * (rows - 59.5)).astype(int)] = True
    n = 400
    cand = np.stack([np.round(rng.uniform(-0.2, 0.2, n), 2), rng.uniform(-5, 95, n),
                     rng.integers(0, 60, n).astype(float), rng.integers(60, 120, n).astype(float)], axis=1)
    cand[:6] = [[0.05, 20.0, 10, 109], [0.05, 20.4, 12, 100], [-0.03, 60.0, 10, 109], [0.0, 75.0, 10, 109],
                [0.0, 76.0, 30, 90], [0.0, 150.0, 0, 119]]  # true sides, near-duplicates, one outside
    for max_sides in (60, 3):
        want = _numpy_kept_sides(wide, cand, 59.5, 40, max_sides)
        keep, support, x_mid = kept_sides(wide, cand[:, 0].copy(), cand[:, 1].copy(), cand[:, 2].astype(np.int64),
                                          cand[:, 3].astype(np.int64), 59.5, 40, max_sides)
        got = [(cand[k, 0], m, int(cand[k, 2]), int(cand[k, 3]), s)
               for k, s, m in zip(keep, support, x_mid, strict=True)]
        assert got == want and len(want) >= 3


def _numpy_longest_runs(filled: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``sides._longest_runs`` before issue 11: at each row, the run so far is the distance to the last False row."""
    h, _w = filled.shape
    rows = np.arange(h)[:, None]
    last_false = np.maximum.accumulate(np.where(filled, -1, rows), axis=0)
    run = np.where(filled, rows - last_false, 0)
    return run.max(axis=0).astype(np.int64), np.argmax(run, axis=0).astype(np.int64)


def test_longest_runs_are_the_numpy_runs() -> None:
    """Random columns with runs of every length, ties between equally long runs, empty and full columns."""
    from app.core.vision.kernels import longest_runs

    rng = np.random.default_rng(11)
    filled = rng.random((150, 300)) < np.linspace(0.0, 1.0, 300)[None, :] ** 0.3
    filled[:, 0] = False
    filled[:, 1] = True
    filled[:, 2] = [r % 10 < 5 for r in range(150)]  # equally long runs: the first counts
    got, want = longest_runs(filled), _numpy_longest_runs(filled)
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    assert got[1][2] == 4 and got[0][0] == 0 and got[0][1] == 150 and len(set(got[0].tolist())) > 20


def _numpy_bridged_runs(hits: np.ndarray, start_within: int | None, gap: int) -> tuple[np.ndarray, np.ndarray]:
    """``core_tube._longest_runs`` before issue 11's kernel: the gaps bridged by two accumulations, the runs'
    starts and ends found by shifted copies."""
    r, n = hits.shape
    idx = np.broadcast_to(np.arange(n), (r, n))
    before = np.maximum.accumulate(np.where(hits, idx, -n - gap - 2), axis=1)
    after = np.minimum.accumulate(np.where(hits, idx, 2 * n + gap + 2)[:, ::-1], axis=1)[:, ::-1]
    filled = hits | (after - before <= gap + 1)
    begins = filled & ~np.pad(filled, ((0, 0), (1, 0)))[:, :-1]
    ends = filled & ~np.pad(filled, ((0, 0), (0, 1)))[:, 1:]
    start_of = np.maximum.accumulate(np.where(begins, idx, 0), axis=1)
    length = np.where(ends, idx - start_of + 1, 0)
    if start_within is not None:
        length = np.where(start_of <= start_within, length, 0)
    at = np.argmax(length, axis=1)
    longest = length[np.arange(r), at]
    return np.where(longest > 0, start_of[np.arange(r), at], 0), longest


@pytest.mark.parametrize("start_within", [None, 0, 3, 40])
def test_bridged_runs_are_the_numpy_runs(start_within: int | None) -> None:
    """Random rows of every density (runs, gaps of every length, ties), an empty and a full row."""
    from app.core.vision.core_tube import GAP_ROWS, _longest_runs

    rng = np.random.default_rng(17)
    hits = rng.random((400, 180)) < np.linspace(0.0, 1.0, 400)[:, None] ** 0.5
    hits[0] = False
    hits[1] = True
    hits[2] = [i % 12 < 5 for i in range(180)]  # equally long runs, gaps of 7 not bridged: the first counts
    got, want = _longest_runs(hits, start_within), _numpy_bridged_runs(hits, start_within, GAP_ROWS)
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    assert len(set(got[1].tolist())) > 20 and int(got[1][0]) == 0
    if start_within is None:
        assert (int(got[0][1]), int(got[1][1])) == (0, 180) and (int(got[0][2]), int(got[1][2])) == (0, 5)


def test_end_closures_of_many_pairs_are_the_numpy_curve_search() -> None:
    """One call for many pairs on one map: each pair's closure as the numpy search gives it alone."""
    from app.core.vision.kernels import end_closures, end_tables

    rng = np.random.default_rng(3)
    along = (rng.random((60, 80)) * 4.0).astype(np.float32)
    xl, xr = rng.uniform(-5, 50, 40), rng.uniform(20, 90, 40)
    y_end = rng.integers(-3, 63, 40).astype(np.int64)
    got = end_closures(*end_tables(along, 2.5), xl, xr, y_end, 0.45)
    want = [_numpy_end_closure(along, a, b, int(y), 2.5, 0.45) for a, b, y in zip(xl, xr, y_end, strict=True)]
    assert got.tolist() == want
    assert (got > 0).sum() > 5


def test_sheared_side_by_side_is_the_numpy_gather() -> None:
    from app.core.vision.kernels import sheared_side_by_side

    rng = np.random.default_rng(8)
    image = rng.random((50, 37)).astype(np.float32)
    slopes = np.round(np.arange(-0.2, 0.2001, 0.01), 3)
    ys = np.arange(50)
    shift = np.round(slopes[:, None] * (ys - 24.5)[None, :]).astype(np.int64)
    cols = np.arange(37)[None, None, :] + shift[:, :, None]
    valid = (cols >= 0) & (cols < 37)
    want = np.where(valid, image[ys[None, :, None], np.clip(cols, 0, 36)], 0.0).astype(np.float32)
    want = want.transpose(1, 0, 2).reshape(50, -1)
    got = sheared_side_by_side(image, shift)
    assert got.dtype == np.float32 and np.array_equal(got, want) and (got == 0).mean() < 0.2


def test_curve_columns_are_numpy_interp_of_the_sorted_curves() -> None:
    """Curves as the core tube search projects them (near-straight, rows rising or falling along the points), a
    wiggly one, rows past both ends and rows on a sample exactly: the same numbers as ``np.interp``."""
    from app.core.vision.kernels import curve_columns

    rng = np.random.default_rng(9)
    t = np.linspace(-1.0, 1.0, 64)
    curves = []
    for _ in range(30):
        v = rng.uniform(200, 800) + rng.uniform(-600, 600) * t + rng.uniform(-5, 5) * t**2
        u = rng.uniform(100, 1800) + rng.uniform(-40, 40) * t + rng.uniform(-3, 3) * t**3
        curves.append(np.stack([u, v], axis=1))
    curves.append(np.stack([rng.uniform(0, 10, 64), np.sort(rng.uniform(0, 1000, 64))[::-1]], axis=1))
    uv = np.array(curves)
    rows = np.concatenate([np.arange(-50.0, 1500.0, 7.0), uv[0, [0, 5, 63], 1]])
    order = np.argsort(uv[:, :, 1], axis=1)
    xp = np.ascontiguousarray(np.take_along_axis(uv[:, :, 1], order, axis=1))
    fp = np.ascontiguousarray(np.take_along_axis(uv[:, :, 0], order, axis=1))
    got = curve_columns(xp, fp, rows)
    for m in range(len(uv)):
        order_m = np.argsort(uv[m, :, 1])
        assert np.array_equal(order[m], order_m)  # one sort of all the curves is each curve's own sort
        want = np.interp(rows, uv[m, order_m, 1], uv[m, order_m, 0])
        assert np.array_equal(got[m], want), m


def test_median_is_numpys_median() -> None:
    """The quickselect median against ``np.median``: odd and even lengths, ties, infinities and NaN, exactly."""
    from app.core.vision.kernels import median

    rng = np.random.default_rng(11)
    for n in [*range(1, 40), 100, 255, 256, 1001]:
        for kind in range(4):
            if kind == 0:
                values = rng.normal(size=n)
            elif kind == 1:
                values = rng.integers(0, 4, size=n).astype(np.float64)  # many ties
            elif kind == 2:
                values = np.round(rng.normal(size=n), 1)
                values[rng.integers(0, n)] = -np.inf
            else:
                values = rng.normal(size=n)
                values[rng.integers(0, n)] = np.nan
            got, want = median(values), float(np.median(values))
            assert got == want or (np.isnan(got) and np.isnan(want)), (n, kind, got, want)
    assert np.isnan(median(np.array([])))
    assert median(np.array([[3, 1], [2, 4]])) == 2.5  # any shape, any dtype: its values


def test_the_tone_curve_s_table_is_the_curve_itself() -> None:
    """``tone.linear_light`` looks whole levels up in a table (issue 11): the same values, bit for bit, as the
    power it replaced, and values between levels still computed."""

    def _inverse_curve(levels: np.ndarray) -> np.ndarray:  # the expression before the table
        c = np.clip(np.asarray(levels, float) / 255.0, 0.0, 1.0)
        return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)

    rng = np.random.default_rng(3)
    whole = rng.integers(0, 256, (120, 90)).astype(np.float32).astype(np.float64)
    assert np.array_equal(linear_light(whole), _inverse_curve(whole))
    assert np.array_equal(linear_light(np.arange(256.0)), _inverse_curve(np.arange(256.0)))
    between = whole + rng.uniform(-0.5, 0.5, whole.shape)
    assert np.array_equal(linear_light(between), _inverse_curve(between))
    outside = np.concatenate([whole.ravel(), [-3.0, 300.0]])  # clipped, as before
    assert np.array_equal(linear_light(outside), _inverse_curve(outside))


def _pairwise_distinct(boxes: list[tuple[int, int, int, int]], nested: bool) -> list[int]:
    """The pair-by-pair test ``side_pairs.locate_pairs`` made before issue 11's matrix form."""
    from app.core.vision.side_pairs import NEAR_DUPLICATE, _overlap_of

    kept: list[int] = []
    for i, box in enumerate(boxes):
        if nested:
            clear = all(min(_overlap_of(box, boxes[k]), _overlap_of(boxes[k], box)) < NEAR_DUPLICATE for k in kept)
        else:
            clear = all(_overlap_of(box, boxes[k]) < 0.3 for k in kept)
        if clear:
            kept.append(i)
    return kept


def test_distinct_pairs_are_the_pairwise_choice() -> None:
    from app.core.vision.side_pairs import _distinct

    rng = np.random.default_rng(11)
    for trial in range(40):
        n = int(rng.integers(0, 120))
        # Boxes clustered in a small area, so that near-duplicates, nesting and exact repeats all occur.
        x, y = rng.integers(0, 60, n), rng.integers(0, 60, n)
        w, h = rng.integers(0, 80, n), rng.integers(0, 80, n)
        boxes = [(int(a), int(b), int(c), int(d)) for a, b, c, d in zip(x, y, w, h, strict=True)]
        boxes += boxes[: n // 10]  # repeats: a box always clashes with itself
        for nested in (True, False):
            assert _distinct(boxes, nested) == _pairwise_distinct(boxes, nested), (trial, nested)


def test_row_strips_are_each_row_s_slices_stacked() -> None:
    from app.core.vision.edges import _row_strips

    rng = np.random.default_rng(5)
    planes = [rng.uniform(0, 255, (40, 60)).astype(np.float32) for _ in range(3)]
    rows = rng.integers(0, 40, 25)
    lo = rng.integers(0, 50, 25)
    hi = lo + rng.integers(0, 10, 25)
    expected = np.concatenate([np.stack([p[y, a:b + 1] for p in planes], axis=1)
                               for y, a, b in zip(rows, lo, hi, strict=True)])
    got = _row_strips(planes, rows, lo, hi)
    assert got.dtype == expected.dtype and got.shape == expected.shape
    assert np.array_equal(got, expected)
