"""The compiled edge-search loops (app/core/vision/kernels.py) against the numpy expressions they replaced.

The numpy versions below are the ones ``edges`` used before issue 11, kept here as the oracle: the kernels
must give the same numbers (to a few ulp: numpy's vectorised power and numba's libm may differ in the
last bit) on random profiles, steps and candidate sets.
"""

from __future__ import annotations

import numpy as np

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


def _numpy_crossings(prof: np.ndarray, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n, length = prof.shape
    idx = np.arange(n)
    offs = OFFSETS.astype(float)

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
    for k in range(-2, 2):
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
    pos, height = level_crossings(prof, centre, OFFSETS)
    want_pos, want_height = _numpy_crossings(prof, centre)
    assert np.array_equal(np.isnan(pos), np.isnan(want_pos))
    assert np.isfinite(pos).sum() > 150  # most rows hold a crossing: the comparison is not of NaNs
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
    for kernel in (kernels.row_profiles, kernels.ransac_votes, kernels.level_crossings, kernels._median):
        assert len(kernel.signatures) == 1, (kernel, kernel.signatures)
