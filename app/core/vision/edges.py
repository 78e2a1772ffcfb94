"""Sub-pixel silhouette edges along many rows, mapped to rectified coordinates and fitted as lines.

Why this design (shared/reference/geometry.md Sec. 5):

- One pixel of edge error is Z/f mm in object space (Eq. 7), about 0.4 mm at 600 mm. A line fitted
  through N rows of independent sub-pixel edge points averages noise down by about sqrt(N), so every
  usable row of the silhouette is measured, not a few contour points.
- The edge points are found in the raw image and then mapped exactly with ``cv2.undistortPoints``
  (rectification ``R1/P1``); the images are never resampled, so the blur that interpolation causes, worst
  near the borders where the paper saw its errors grow, never touches an edge.
- Bias matters more than noise. The shaded limb darkens towards the silhouette, which moves a gradient
  maximum inwards; so the edge is located where the profile crosses the level half-way between the
  background and the package *next to the edge* (a blurred step's centre), and the gradient peak only
  says where to look.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from app.core.vision.camera import Eye
from app.core.vision.kernels import level_crossings, median, ransac_votes, row_profiles
from app.core.vision.limb import dark_limb_shift
from app.core.vision.separate import MIN_SEPARATION, Separation, separating_plane, separation, shading_invariant
from app.core.vision.solver import EdgeLine
from app.core.vision.tone import linear_light

FloatArray = NDArray[np.float64]

SCAN_IN_PX = 20  # the first pass starts this far inside the coarse outline (cells are only as exact as their
# quarter-size image and the regrowth of their edges allow) ...
# ... and scans this far outward: a few pixels more than a cell can be off, and no further, so that a
# neighbouring bobbin's brighter silhouette beyond a faint dark limb never enters the search.
SCAN_OUT_PX = 24
REFINE_PX = 3  # half-window around the first line fit for the second pass
AIM_ROW_STEP = 3  # rows used by the first pass: one in this many
LEVEL_OFFSETS = (2, 3, 4)  # samples this far either side of the edge give the two plateau trends
CLEAR_STEP = 25.0  # grey levels: a silhouette step this high in grey needs no colour channel
MIN_GRADIENT = 4.0  # grey levels per pixel: below this no row holds a usable silhouette step
MIN_ROWS = 12
# Systematic edge-location error (px, one sigma) that averaging over rows cannot remove: the residual bias
# of the blurred-step model at a shaded limb, JPEG blocking, and what calibration leaves in the
# rectification. Measured on renders with known truth (bench/table1.py: per-line offsets of 0.05-0.13 px);
# added to each line's offset variance so that the reported uncertainty covers it.
EDGE_BIAS_PX = 0.08
# The same for a side located by the dark-limb model (``limb``): its scatter on the renders (0.2 px at most).
LIMB_MODEL_PX = 0.15
# What lies beside a silhouette moves the located step: a texture stripe, a gravel stone, a limb's shading
# that continues the step inwards. Rows do not average it away, because the disturbance runs along the edge.
# A side's offset from the analytic silhouette grew with two things that can be measured without truth
# (bench/offaxis.py renders, where it reached 2 px; docs/measurement.md section 5): the scatter of its rows
# about the line, and a weak step (a disturbance of a given size moves a step in proportion to 1/height).
# One sigma of that offset, in px: SCATTER_BIAS_SHARE of the rows' RMS residual and CONTRAST_BIAS_PX_LEVELS
# over the median step height (encoded grey levels), in quadrature. Chosen on the off-axis renders,
# checked on the foreign sample (docs/measurement.md).
SCATTER_BIAS_SHARE = 0.5
CONTRAST_BIAS_PX_LEVELS = 3.5


def located_bias_px(residual_px: float, step_levels: float) -> float:
    """One sigma of a located side's systematic offset (px) from its rows' RMS scatter about the fitted line
    (px) and its median step height (grey levels): see ``SCATTER_BIAS_SHARE``."""
    return math.hypot(SCATTER_BIAS_SHARE * residual_px, CONTRAST_BIAS_PX_LEVELS / max(step_levels, 1.0))


@dataclass(frozen=True)
class RawEdge:
    """Edge points of one silhouette in raw pixel coordinates: x (N,), y (N,), contrast (N,); ``width_px``: the
    steps' median width at half their gradient's height where they are smeared, else 0 (``smear_width_px``)."""

    x: FloatArray
    y: FloatArray
    contrast: FloatArray
    width_px: int = 0


def _profiles(img: NDArray[np.float32], rows: NDArray[np.int64], starts: NDArray[np.int64], length: int,
              reverse: bool = False) -> FloatArray:
    """(len(rows), length) row profiles beginning at ``starts``, each the [1, 2, 1] mean of three rows;
    reversed along the window where ``reverse`` (compiled: ``kernels.row_profiles``)."""
    return row_profiles(np.ascontiguousarray(img, np.float32), rows.astype(np.int64), starts.astype(np.int64),
                        int(length), bool(reverse))


def _level_crossings(prof: FloatArray, centre: NDArray[np.int64], offsets: NDArray[np.int64] | None = None
                     ) -> tuple[FloatArray, FloatArray]:
    """Sub-pixel positions (index units) of the blurred step nearest ``centre`` in each profile.

    The step is modelled as a blur of two sloping plateaus. Each plateau's trend is fitted to the samples
    2-4 px to its side of the peak and extrapolated to the edge; the edge is where the profile crosses
    the mean of the two extrapolated levels. A flat-plateau model would read a shaded limb (darkening
    towards the silhouette) as a step of the wrong height and put the edge up to half a pixel off.
    Returns (position, step height); position is NaN where no crossing lies within 2 px of the peak.
    """
    # The blur of the optics happens in linear light, before the camera's tone curve: the step's centre is
    # where the *linear* profile crosses the mean of its linear plateaus (issue 10: in encoded levels the
    # crossing moves towards the darker side, 0.3-0.5 px on the foreign sample). The steepest point in
    # encoded levels lies towards the darker side too: the kernel re-centres on the linear one first. The
    # step height stays in encoded levels: the contrast thresholds and weights are stated in them.
    offsets = _LEVEL_OFFSETS if offsets is None else offsets
    # A smeared step's flat-topped gradient peaks anywhere on its ramp: its plateaus are sampled again about the
    # crossing found (WIDE_PASSES), so that both lie as far from the step. Sharp steps keep the one pass.
    wide = offsets[0] > _LEVEL_OFFSETS[0]
    return level_crossings(np.ascontiguousarray(prof, np.float64), centre.astype(np.int64), offsets,
                           int(offsets[0]), WIDE_PASSES if wide else 1)


_LEVEL_OFFSETS = np.asarray(LEVEL_OFFSETS, np.int64)
# A silhouette smeared along the rows (the robot moving along the aisle during the exposure) or out of focus:
# its steps are wider than the plateau samples allow for. The samples 2-4 px from the peak then lie on the ramp,
# the plateaus' trends extrapolated from them are the ramp itself, and the crossing falls wherever the row's
# flat-topped gradient peaked (6 px of smear on renders: rows scattered by 1-1.4 px, sides "bending" by over a
# pixel, readings flagged `shape_inconsistent`). Where both sides of an eye's silhouette are at least
# WIDE_STEP_PX wide at half their gradient's height (``measure_silhouette``), both are located again with the
# plateaus sampled about as far out as the steps are wide (``wide_offsets``). Sharp steps are 2-4 px wide (the
# foreign sample 2-4, the project's renders 2-3). Both sides, because a smear is the image's: a limb's shading
# widens one side's step too, inwards only, and sampling further inside moves that side further in (the off-axis
# renders, where a per-side rule moved four readings 0.1 mm the wrong way and one 0.57 mm off unflagged).
WIDE_STEP_PX = 5
WIDE_PASSES = 3


def wide_offsets(width_px: int) -> NDArray[np.int64]:
    """Plateau sample offsets for steps ``width_px`` wide at half height: as many as ``LEVEL_OFFSETS``, from one
    pixel short of the width (6 px: 5-7); the default ones below ``WIDE_STEP_PX``. A smeared step's gradient is
    flat along its ramp, so the peak the samples are taken from may lie half the width off the step's centre:
    from half the width out one side's samples still touch the ramp (an analytic 6-px smear: 0.2 px off,
    scattered by 0.3 px); from the full width, 0.05 px (tests/test_edges.py)."""
    if width_px < WIDE_STEP_PX:
        return _LEVEL_OFFSETS
    first = width_px - 1
    return np.arange(first, first + len(LEVEL_OFFSETS), dtype=np.int64)


SMEAR_OUTER_SHARE = 0.2


def _half_max_runs(grad: FloatArray, peak: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Per row of ``grad`` (rows, window), the first column on each side of ``peak`` below half its gradient."""
    n, length = grad.shape
    idx = np.arange(length)[None, :]
    low = grad < 0.5 * grad[np.arange(n), peak][:, None]
    left = np.where(low & (idx < peak[:, None]), idx, -1).max(axis=1)
    right = np.where(low & (idx > peak[:, None]), idx, length).min(axis=1)
    return left, right


def smear_width_px(prof: FloatArray, grad: FloatArray, peak: NDArray[np.int64], pos: FloatArray) -> int:
    """The steps' median width at half their gradient's height (px) where they are smeared, else 0.

    ``prof``: (rows, window) encoded profiles in scan order (inside -> outside), ``grad``: their gradients,
    ``peak``: each row's step, ``pos``: its located crossing in linear light (window units). A smear or a
    defocus widens a step on both sides of the silhouette alike; a limb's shading widens it inwards only (the
    dark-limb model's case). So each row's run of gradients of at least half the peak's is measured, in linear
    light (where a smear's ramp is straight: in encoded levels it is steepest at its dark end), whole and from
    the crossing outwards: wide (``WIDE_STEP_PX``) with at least ``SMEAR_OUTER_SHARE`` of it outside is a smear.
    Chosen on renders and an analytic step: a 6-px smear put 0.28-0.6 of its run outside the crossing (the
    analytic step 0.28, the renders' 0.29-0.6), the limbs of a bobbin lit from the camera at most 0.12."""
    if len(prof) == 0:
        return 0
    every = slice(None, None, 4)  # the cheap test first, on a quarter of the rows: nearly every side is sharp
    left, right = _half_max_runs(grad[every], peak[every])
    if int(np.median(right - left - 1)) < WIDE_STEP_PX:
        return 0
    left, right = _half_max_runs(_gradient(linear_light(prof)), peak)
    width = int(np.median(right - left - 1))
    outer = float(np.median(right - 1 - pos))
    return width if width >= WIDE_STEP_PX and outer >= SMEAR_OUTER_SHARE * width else 0


def _gradient(prof: FloatArray) -> FloatArray:
    grad = np.zeros_like(prof)
    grad[:, 1:-1] = 0.5 * (prof[:, 2:] - prof[:, :-2])
    return np.abs(grad)


def _nearest_step(grad: FloatArray) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Per row, the step nearest the window's centre among the row's clear local maxima.

    The second pass is aimed by the first to within a fraction of a pixel; taking the nearest clear
    step rather than the strongest keeps a background edge a few pixels away from winning the row.
    """
    n, length = grad.shape
    row_max = grad.max(axis=1, keepdims=True)
    is_max = np.zeros_like(grad, dtype=bool)
    is_max[:, 1:-1] = ((grad[:, 1:-1] >= grad[:, :-2]) & (grad[:, 1:-1] > grad[:, 2:])
                       & (grad[:, 1:-1] >= np.maximum(MIN_GRADIENT, 0.3 * row_max)))
    centre = (length - 1) / 2
    dist = np.where(is_max, np.abs(np.arange(length)[None, :] - centre), np.inf)
    peak = np.argmin(dist, axis=1)
    return peak.astype(np.int64), np.isfinite(dist[np.arange(n), peak])


BEYOND_PX = 2.0  # a line outside another lies at least this far beyond it (RANSAC_INLIER_PX)
RANSAC_TRIALS = 300
RANSAC_INLIER_PX = 2.0  # raw silhouettes bend by about a pixel over their length with the lens distortion
CANDIDATES_PER_ROW = 4


def _coherent_steps(grad: FloatArray, rows: NDArray[np.int64], origin: FloatArray, direction: int,
                    seed: int = 0, allowed: NDArray[np.bool_] | None = None
                    ) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Per row, the step that lies on the straight line through the most rows.

    ``grad``: (rows, window) absolute gradients in scan order; window index i of row k lies at image
    column ``origin[k] + direction * i`` (windows start at each row's own guess, so lines are fitted in
    image columns, never in window indices). Every row offers its strongest local maxima; the
    silhouette is the one straight line that runs through nearly all rows, while texture, the limb's
    shading and fibres give steps at scattered places (RANSAC over pairs of candidates).
    ``allowed`` (same shape as ``grad``) restricts the candidates, e.g. to beyond a line already found.
    Returns (index in the window, found) per row.
    """
    n, _length = grad.shape
    if allowed is not None:
        grad = np.where(allowed, grad, 0.0)
    threshold = max(MIN_GRADIENT, 0.25 * median(grad.max(axis=1)))
    is_max = np.zeros_like(grad, dtype=bool)
    is_max[:, 1:-1] = (grad[:, 1:-1] >= grad[:, :-2]) & (grad[:, 1:-1] > grad[:, 2:]) & (grad[:, 1:-1] >= threshold)
    strength = np.where(is_max, grad, 0.0)
    top = np.argpartition(-strength, CANDIDATES_PER_ROW, axis=1)[:, :CANDIDATES_PER_ROW]
    valid = np.take_along_axis(strength, top, axis=1) > 0
    row_idx = np.repeat(np.arange(n), CANDIDATES_PER_ROW).reshape(n, -1)
    top_x = origin[:, None] + direction * top  # image columns of the candidates
    cx, cy, ci = top_x[valid].astype(float), rows[row_idx[valid]].astype(float), row_idx[valid]
    if len(cx) < 2:
        return np.zeros(n, np.int64), np.zeros(n, bool)
    rng = np.random.default_rng(seed)
    mid_row = median(cy)
    upper = np.flatnonzero(cy <= mid_row)
    lower = np.flatnonzero(cy > mid_row)
    if len(upper) == 0 or len(lower) == 0:
        upper = lower = np.arange(len(cx))
    a = rng.choice(upper, RANSAC_TRIALS)
    b = rng.choice(lower, RANSAC_TRIALS)
    # Per trial the rows, not candidates, near its line: a row counts once however many of its maxima are near.
    score, slope = ransac_votes(cx, cy, ci.astype(np.int64), a.astype(np.int64), b.astype(np.int64), n,
                                RANSAC_INLIER_PX)
    best = int(np.argmax(score))
    line = cx[a[best]] + slope[best] * (rows.astype(float) - cy[a[best]])
    # Per row, the candidate nearest the winning line, if it is an inlier.
    dist = np.abs(top_x - line[:, None]) + np.where(valid, 0.0, np.inf)
    pick = np.argmin(dist, axis=1)
    found = dist[np.arange(n), pick] <= RANSAC_INLIER_PX
    return top[np.arange(n), pick].astype(np.int64), found


def find_edge_points(gray: NDArray[np.float32], rows: NDArray[np.int64], guess_x: FloatArray, side: str,
                     scan_out_px: int | None = None, refine_px: int = 0, scan_in_px: int = SCAN_IN_PX,
                     beyond_x: FloatArray | None = None, offsets: NDArray[np.int64] | None = None,
                     smear: bool = False) -> RawEdge:
    """Sub-pixel silhouette positions on each row, searched from ``guess_x``.

    ``side``: "left" (background at smaller x) or "right".
    With ``scan_out_px`` (first pass) each row is searched from ``scan_in_px`` inside the guess to
    ``scan_out_px`` outside it, and the step on the line through most rows wins (``_coherent_steps``).
    Without it (second pass, aimed by the first) the clear step nearest the guess within ``REFINE_PX``
    (or ``refine_px``, when given) wins. ``beyond_x`` (first pass only): per row, a column the step must
    lie more than ``BEYOND_PX`` outside of (the search for a line outside one already found). ``offsets``: the
    plateau samples (``wide_offsets``; ``LEVEL_OFFSETS`` unless given). ``smear``: also measure whether the
    steps are smeared (``RawEdge.width_px``; the second pass asks, once per side).
    """
    offsets = _LEVEL_OFFSETS if offsets is None else offsets
    outward = -1 if side == "left" else 1
    guess = np.round(guess_x).astype(np.int64)
    pad = int(offsets[-1]) + 2
    if scan_out_px is not None:
        near, far = scan_in_px, scan_out_px
    else:
        near = far = refine_px or REFINE_PX
    # Window in scan order: index 0 is `near` px inside the guess, increasing outwards.
    length = near + far + 1 + 2 * pad
    start = guess - near - pad if outward > 0 else guess - far - pad
    prof = _profiles(gray, rows, start, length, reverse=outward < 0)  # scan order: inside -> outside
    grad = _gradient(prof)
    inner = grad[:, pad:length - pad]
    if scan_out_px is not None:
        # Column of window index 0 (after the level padding), in scan order.
        origin = (start + pad).astype(float) if outward > 0 else (start + length - 1 - pad).astype(float)
        allowed = None
        if beyond_x is not None:
            cols = origin[:, None] + outward * np.arange(inner.shape[1])[None, :]
            allowed = outward * (cols - beyond_x[:, None]) > BEYOND_PX
        peak, found = _coherent_steps(inner, rows, origin, outward, allowed=allowed)
    else:
        peak, found = _nearest_step(inner)
    pos, contrast = _level_crossings(prof, peak + pad, offsets)
    # Back from scan order to image columns.
    x = start + pos if outward > 0 else start + (length - 1 - pos)
    # Windows may run past the image border (the profile repeats the border pixel there); an edge is
    # kept only where its level samples lie inside the image.
    w = gray.shape[1]
    margin = int(offsets[-1]) + 1
    ok = found & np.isfinite(x) & (x >= margin) & (x <= w - 1 - margin)
    width = smear_width_px(prof[ok], grad[ok], (peak + pad)[ok], pos[ok]) if smear else 0
    return RawEdge(x[ok], rows[ok].astype(np.float64), contrast[ok], width)


def _effective_count(res: FloatArray) -> float:
    """Number of independent residuals, allowing for correlation between neighbouring rows.

    Texture, JPEG blocks and the [1, 2, 1] row mean correlate adjacent residuals; ignoring that would
    make the reported uncertainty too small. n_eff = n / (1 + 2 sum_k rho_k) over the first lags.
    """
    n = len(res)
    r = res - res.mean()
    var = float(r @ r) / n
    if var <= 0 or n < 8:
        return float(n)
    tau = 1.0
    for k in range(1, min(16, n // 4)):
        rho = float(r[:-k] @ r[k:]) / (n * var)
        if rho <= 0.05:
            break
        tau += 2.0 * rho
    return max(n / tau, 2.0)


def fit_edge_line(x: FloatArray, y: FloatArray, min_points: int = MIN_ROWS, floor_px: float = 0.25,
                  contrast: FloatArray | None = None) -> EdgeLine | None:
    """Robust weighted line ``x = slope (y - y_ref) + x_ref`` through edge points; None if too few survive.

    Weights: the variance of a step's located position grows as 1/contrast^2, so each row is weighted
    by its step height squared (relative to the median). Rows where the background is nearly as bright
    as the limb carry little information and, worse, a shape-dependent bias; the weight keeps them from
    pulling the line. Then points beyond 3 robust sigmas (never tighter than ``floor_px``) are dropped,
    up to three times: rows where a background edge or a stray fibre won the search.
    """
    keep = np.isfinite(x) & np.isfinite(y)
    if contrast is None:
        w_all = np.ones(len(x))
    else:
        c2 = np.asarray(contrast, float) ** 2
        w_all = np.clip(c2 / max(median(c2[keep]) if keep.any() else 1.0, 1e-9), 0.01, 4.0)

    def solve(mask: NDArray[np.bool_]) -> tuple[float, float, float, float, float]:
        """Weighted least squares in closed form: (slope, x_ref, y_ref, sum w, sum w (y - y_ref)^2).

        About y_ref = the weighted mean row, slope and offset decouple: the normal equations are diagonal.
        """
        wm, ym, xm = w_all[mask], y[mask], x[mask]
        sw = float(wm.sum())
        yr = float(wm @ ym) / sw
        x0 = float(wm @ xm) / sw
        dy = ym - yr
        syy = float(wm @ (dy * dy))
        slope = float(wm @ (dy * (xm - x0))) / syy if syy > 0 else 0.0
        return slope, x0, yr, sw, syy

    for _ in range(4):
        if keep.sum() < min_points:
            return None
        slope, x0, yr, _, _ = solve(keep)
        res_all = x - (slope * (y - yr) + x0)
        kept = res_all[keep]
        mad = median(np.abs(kept - median(kept)))
        limit = max(3.0 * 1.4826 * mad, floor_px)
        new_keep = keep & (np.abs(res_all) <= limit)
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    if keep.sum() < min_points:
        return None
    slope, x0, yr, sw, syy = solve(keep)
    if syy <= 0:
        return None
    w = w_all[keep]
    res = x[keep] - (slope * (y[keep] - yr) + x0)
    n = int(keep.sum())
    sigma2 = float(np.sum(w * res**2)) / max(n - 2, 1)
    order = np.argsort(y[keep])
    inflate = n / _effective_count(np.asarray((res * np.sqrt(w))[order]))
    cov = sigma2 * inflate * np.diag([1.0 / syy, 1.0 / sw])
    return EdgeLine(slope, x0, yr, cov, (float(y[keep].min()), float(y[keep].max())), n,
                    float(np.sqrt(np.mean(res**2))))


@dataclass(frozen=True)
class Silhouette:
    """The two fitted silhouette lines of one object in one eye (rectified coordinates)."""

    left: EdgeLine
    right: EdgeLine
    raw_x_span: tuple[float, float]  # raw-image x extent of the edge points, for the border check
    # The located raw-image edge points (x, y) of the left and the right side, for the debug picture.
    raw_points: tuple[tuple[FloatArray, FloatArray], ...] = field(default=(), compare=False)
    # The plane each side was located on (grey, a colour channel, or a ``separate`` plane), for the probes
    # that look at the same sides again (straightness).
    planes: tuple[NDArray[np.float32], ...] = field(default=(), compare=False)
    # Per side, every line it may be (the first is ``left`` / ``right``): see ``measure_silhouette``. Found
    # only when first asked for (``alternatives``): where the located sides agree, nobody asks.
    more: _Alternatives = field(default_factory=lambda: _Alternatives(None, ((), ())), compare=False)
    # Side ``k`` (0 left) located within ``REFINE_PX`` of a rectified line (x, y points) predicted from elsewhere
    # (``silhouettes.consistent_sides``: the fourth tangent of the circle the other three sides fit).
    near: Callable[[int, FloatArray, FloatArray], SideFit | None] | None = field(default=None, compare=False)

    @property
    def alternatives(self) -> tuple[tuple[SideFit, ...], tuple[SideFit, ...]]:
        return self.more.get()

    def add_alternative(self, side: int, fit: SideFit) -> int:
        """Side ``side`` may also be ``fit``: appended to its alternatives; its index there."""
        alts = list(self.alternatives)
        alts[side] = (*alts[side], fit)
        self.more.value = (alts[0], alts[1])
        return len(alts[side]) - 1

    @staticmethod
    def of(left: Sequence[SideFit], right: Sequence[SideFit], pick: tuple[int, int] = (0, 0),
           more: _Alternatives | None = None) -> Silhouette:
        """The silhouette of side fits, taking alternative ``pick[0]`` on the left and ``pick[1]`` on the
        right; every fit stays among the alternatives (or ``more`` finds them when asked)."""
        a, b = left[pick[0]], right[pick[1]]
        xs = np.concatenate([a.x, b.x])
        return Silhouette(a.line, b.line, (float(xs.min()), float(xs.max())), ((a.x, a.y), (b.x, b.y)),
                          (a.plane, b.plane), more or _Alternatives(None, (tuple(left), tuple(right))))

    def choose(self, pick: tuple[int, int]) -> Silhouette:
        if pick == (0, 0) or not self.alternatives[0]:
            return self
        return Silhouette.of(self.alternatives[0], self.alternatives[1], pick)


@dataclass
class _Alternatives:
    """A silhouette's side alternatives, computed once when first asked for."""

    compute: Callable[[], tuple[tuple[SideFit, ...], tuple[SideFit, ...]]] | None
    value: tuple[tuple[SideFit, ...], tuple[SideFit, ...]] | None = None

    def get(self) -> tuple[tuple[SideFit, ...], tuple[SideFit, ...]]:
        if self.value is None:
            assert self.compute is not None
            self.value, self.compute = self.compute(), None
        return self.value


def _aim(channels: Sequence[NDArray[np.float32]], rows: NDArray[np.int64], guess: FloatArray, side: str,
         min_points: int, scan_in_px: int = SCAN_IN_PX, scan_out_px: int = SCAN_OUT_PX,
         beyond: EdgeLine | None = None) -> tuple[NDArray[np.float32], EdgeLine] | None:
    """First pass on grey, and on the colour channels where grey shows no clear silhouette.

    A dark limb can be the same grey as the wall behind it and still differ in colour. Each channel is
    scored by (rows found) x (median step height); grey is kept unless a colour channel scores twice as
    high, because grey is JPEG's full-resolution luma while colour is subsampled (4:2:0), which blurs and
    shifts colour edges. Returns (the channel, loose raw-image line).
    """
    best: tuple[float, int, EdgeLine] | None = None
    beyond_x = None if beyond is None else np.asarray(beyond.slope * (rows - beyond.y_ref) + beyond.x_ref, float)
    for k, channel in enumerate(channels):
        if k > 0 and best is not None and best[1] == 0 and best[2].n_points >= 0.8 * len(rows) and \
                best[0] / best[2].n_points >= CLEAR_STEP:
            break  # grey is clear: no need to look at colour
        first = find_edge_points(channel, rows, guess, side, scan_out_px=scan_out_px, scan_in_px=scan_in_px,
                                 beyond_x=beyond_x)
        if len(first.x) < min_points:
            continue
        # Raw silhouettes bend a little with the lens distortion: a loose fit only aims the second pass.
        fit_raw = fit_edge_line(first.x, first.y, min_points, floor_px=1.5)
        if fit_raw is None:
            continue
        score = fit_raw.n_points * median(np.abs(first.contrast))
        if best is None or score > (2.0 if best[1] == 0 else 1.0) * best[0]:
            best = (score, k, fit_raw)
    return None if best is None else (channels[best[1]], best[2])


PLANE_MARGIN_PX = 48  # a separating plane covers this much beyond the guesses: the scans, the straightness
# probe (``straightness.SideBends``, 30 px) and the edge model's level samples all look inside it
ALTERNATIVE_APART_PX = 1.0  # a side's alternative lies at least this far from every other one (rectified px)
MAX_OUTER_LINES = 2  # lines looked for outside the located one, each outside the last
OUTER_SUPPORT = 0.5  # ... each on at least this fraction of the rows: a silhouette runs the package's length


def moved_px(located: EdgeLine, other: EdgeLine) -> float:
    """How far near-vertical line ``other`` lies to the right of ``located`` at the located line's reference row
    (px; negative: to its left)."""
    return other.x_ref + other.slope * (located.y_ref - other.y_ref) - located.x_ref


def _apart_px(a: EdgeLine, b: EdgeLine) -> float:
    """How far two near-vertical lines lie apart at the first one's reference row (px)."""
    return abs(moved_px(a, b))


def _separating(channels: Sequence[NDArray[np.float32]], rows: NDArray[np.int64], guess: FloatArray, side: str,
                aim: slice, invariant: bool = False) -> NDArray[np.float32] | None:
    """The plane that separates the yarn from the wall beside one side best (``separate.separation``), or with
    ``invariant`` the one blind to the yarn's shading (``separate.shading_invariant``), where it separates them
    at all; None for a grey image."""
    if len(channels) < 4:
        return None
    sep: Separation | None = (shading_invariant(channels[1:4], rows[aim], guess[aim], side) if invariant
                              else separation(channels[0], channels[1:4], rows[aim], guess[aim], side))
    if sep is None or sep.colour_snr < MIN_SEPARATION:
        return None
    columns = (int(np.floor(guess.min())) - PLANE_MARGIN_PX, int(np.ceil(guess.max())) + PLANE_MARGIN_PX)
    # Rows too: the straightness probe looks at the package's whole outline, beyond the straight rows.
    reach = int(0.25 * (rows.max() - rows.min())) + 4
    return separating_plane(channels[1:4], sep, (int(rows.min()) - reach, int(rows.max()) + reach), columns)


@dataclass(frozen=True)
class SideFit:
    """One located silhouette side: its rectified line, raw edge points and the plane it was aimed on (where
    it stands out most: the probes that look at the side again use it)."""

    line: EdgeLine
    x: FloatArray
    y: FloatArray
    plane: NDArray[np.float32] = field(compare=False)
    width_px: int = 0  # the located steps' median width at half height where smeared, else 0 (``smear_width_px``)


def _locate_side(plane: NDArray[np.float32], refine_on: Sequence[NDArray[np.float32]], fit_raw: EdgeLine,
                 rows: NDArray[np.int64], side: str, eye: Eye, min_points: int, smear_px: int = 0,
                 blind: Callable[[FloatArray, FloatArray], float | None] | None = None) -> SideFit | None:
    """Second pass around the aimed line ``fit_raw``: the clear step nearest it on every row, on the first
    plane of ``refine_on`` that shows it on most rows (grey's full resolution before a colour plane's 4:2:0
    chroma), then the dark-limb correction and the rectified line fit. ``smear_px``: the width of the eye's
    smeared steps (``measure_silhouette``), whose plateaus are sampled beyond them (``wide_offsets``).
    ``blind``: where the side sits on the plane blind to the yarn's shading, relative to edge points, asked only
    where the limb model would move a grey side outwards (``limb.dark_limb_shift``)."""
    predicted = np.asarray(fit_raw.slope * (rows - fit_raw.y_ref) + fit_raw.x_ref, np.float64)
    offsets = wide_offsets(smear_px) if smear_px >= WIDE_STEP_PX else None
    second, refined = None, plane
    for candidate in refine_on:
        second = find_edge_points(candidate, rows, predicted, side, offsets=offsets, smear=offsets is None)
        refined = candidate
        if len(second.x) >= 0.6 * len(rows):
            break
    if second is None or len(second.x) < min_points:
        return None
    outward = -1 if side == "left" else 1
    confirm = None if blind is None or refined is not plane else (lambda: blind(second.x, second.y))
    shift = dark_limb_shift(refined, second.x, second.y, outward, confirm)
    x = second.x + outward * shift
    rx, ry = eye.rectify(x, second.y)
    line = fit_edge_line(rx, ry, min_points, contrast=second.contrast)
    if line is None:
        return None
    cov = line.cov.copy()
    cov[1, 1] += EDGE_BIAS_PX**2 + (LIMB_MODEL_PX**2 if shift else 0.0)
    bias = located_bias_px(line.residual_px, median(np.abs(second.contrast)))
    line = replace(line, cov=cov, bias_px=bias, step_width_px=smear_px if offsets is not None else 0)
    return SideFit(line, x, second.y, plane, second.width_px)


def _side_fits(channels: Sequence[NDArray[np.float32]], rows: NDArray[np.int64], guess: FloatArray, side: str,
               scan: tuple[int, int], eye: Eye, min_points: int, smear_px: int = 0, shaded: bool = True
               ) -> tuple[list[SideFit], Callable[[], list[SideFit]]]:
    """The located line of one side (in a list: empty where none), and a function that adds every other line
    the side may be and returns them all, the located one first (``measure_silhouette``; ``shaded``: the located
    line may be moved by the limb model on the shading-blind plane's word, ``limb.dark_limb_shift``)."""
    aim = slice(None, None, AIM_ROW_STEP)  # the first pass only aims the second: every third row is enough
    aim_points = max(min_points // AIM_ROW_STEP, 6)
    fits: list[SideFit] = []

    def add(aimed: tuple[NDArray[np.float32], EdgeLine] | None, refine_on: Sequence[NDArray[np.float32]],
            blind: Callable[[FloatArray, FloatArray], float | None] | None = None) -> None:
        if aimed is None:
            return
        fit = _locate_side(aimed[0], refine_on or [aimed[0]], aimed[1], rows, side, eye, min_points, smear_px, blind)
        if fit is not None and all(_apart_px(fit.line, other.line) > ALTERNATIVE_APART_PX for other in fits):
            fits.append(fit)

    def blind_offset(x: FloatArray, y: FloatArray) -> float | None:
        """How far outside edge points (x, y) the side lies on the plane blind to the yarn's shading (px, the
        median over rows), where yarn and wall differ in hue enough to locate it there; else None."""
        plane = _separating(channels, rows, guess, side, aim, invariant=True)
        aimed_blind = None if plane is None else _aim([plane], rows[aim], guess[aim], side, aim_points, *scan)
        fit = None if aimed_blind is None else _locate_side(aimed_blind[0], [aimed_blind[0]], aimed_blind[1], rows,
                                                             side, eye, min_points)
        if fit is None:
            return None
        order = np.argsort(fit.y)
        outward = -1 if side == "left" else 1
        return median(outward * (np.interp(y, fit.y[order], fit.x[order]) - x))

    aimed = _aim(channels, rows[aim], guess[aim], side, aim_points, *scan)
    add(aimed, [], blind_offset if shaded and len(channels) >= 4 else None)

    def more() -> list[SideFit]:
        # Lines outside the located one: the texture of a package near its limb is squeezed into stripes
        # parallel to the silhouette (the surface turns away from the camera), and one of them can step more
        # than a faint silhouette does; the silhouette is never *inside* a texture stripe.
        beyond = aimed[1] if aimed is not None else None
        outer_points = max(aim_points, int(OUTER_SUPPORT * len(rows[aim])))
        for _ in range(MAX_OUTER_LINES):
            if beyond is None:
                break
            outer = _aim(channels, rows[aim], guess[aim], side, outer_points, *scan, beyond=beyond)
            add(outer, [])
            beyond = outer[1] if outer is not None else None
        separating = _separating(channels, rows, guess, side, aim)
        if separating is not None:
            add(_aim([separating], rows[aim], guess[aim], side, aim_points, *scan), [channels[0], separating])
        return fits

    return fits, more


def measure_silhouette(channels: Sequence[NDArray[np.float32]], rows: NDArray[np.int64], guess_left: FloatArray,
                       guess_right: FloatArray, eye: Eye, min_points: int = MIN_ROWS,
                       outline_px: int | None = None, shaded: bool = True) -> Silhouette | None:
    """Both silhouette lines of an object from coarse raw-image outline positions on ``rows``.

    ``channels``: the image as float32 planes (grey first, then colour channels), all (H, W), of ``eye``;
    the lines are fitted in its rectified frame.
    ``outline_px``: how far the coarse outline may be off; the first pass searches that far inside it and
    4 px further outside (default: ``SCAN_IN_PX`` in, ``SCAN_OUT_PX`` out, for the cell outlines). A
    narrower search keeps a straight texture line inside a dark limb from taking the place of the side.
    Two passes: a wide, coherent search seeded by the coarse outline on every channel, then a narrow one
    on the clearest channel around the first fit, which discards rows where clutter won the wide search.

    Each side may also be another line than the one located: a coherent line outside it, or the one aimed
    on the plane that best separates the yarn from the wall in colour (``separate``). These are the side's
    alternatives (``Silhouette.alternatives``), found only when first asked for; which line is the
    silhouette only the other eye can tell (``silhouettes.consistent_sides``).

    ``shaded``: a side located on a limb as dark as the wall may be moved out by the limb model where the plane
    blind to the yarn's shading says so (``limb.dark_limb_shift``); for a package's sides, not a core tube's stub
    of a few dozen rows, whose median profile and colour strips are too short to say it (foreign sample c007:
    its core 0.02 mm small without, 0.11 mm large with).
    """
    scan = (SCAN_IN_PX, SCAN_OUT_PX) if outline_px is None else (outline_px, outline_px + 4)
    sides = _both_sides(channels, rows, (guess_left, guess_right), scan, eye, min_points, 0, shaded)
    if sides is None:
        return None
    # Both sides smeared: the eye's image is smeared or out of focus (WIDE_STEP_PX), not a limb shaded.
    located_left, located_right = sides[0][0][0], sides[0][1][0]
    smear = min(located_left.width_px, located_right.width_px)
    if smear >= WIDE_STEP_PX:
        sides = _both_sides(channels, rows, (guess_left, guess_right), scan, eye, min_points, smear, shaded) or sides
    found, extend = sides
    # The alternatives cost as much as the located sides again; they are found only when asked for.
    lazy = _Alternatives(lambda: (tuple(extend[0]()), tuple(extend[1]())))

    def near(side: int, rect_x: FloatArray, rect_y: FloatArray) -> SideFit | None:
        raw_x, raw_y = eye.unrectify(np.asarray(rect_x, float), np.asarray(rect_y, float))
        order = np.argsort(raw_y)
        guess = np.interp(rows.astype(float), raw_y[order], raw_x[order])
        aimed = fit_edge_line(guess, rows.astype(float), min_points, floor_px=1.5)
        if aimed is None:
            return None
        fit = _locate_side(channels[0], channels, aimed, rows, ("left", "right")[side], eye, min_points, smear)
        colour = channels[1:4] if len(channels) >= 4 else channels[:1]
        if fit is None or not _beside_is_background(colour, fit, found[side][0], side):
            return None
        return replace(fit, line=replace(fit.line, completed=True))

    return replace(Silhouette.of(found[0][:1], found[1][:1], more=lazy), near=near)


GAP_MARGIN_PX = 2  # columns left out either side of a line when its two sides' colours are compared
GAP_MIN_PX = 4  # a gap narrower than this between a line and the located one is not looked at
STEP_STRIP_PX = 7  # the strips either side of a line whose mean colours make its step (``colour_step``)
COMPLETED_MIN_STEP = 0.35  # a completed side steps at least this share of what the located side steps


def _beside_is_background(planes: Sequence[NDArray[np.float32]], fit: SideFit, located: SideFit, side: int) -> bool:
    """Whether what lies between a side found inside the located one and the located one is another material
    than the package just inside the side found: background, so that the located side was an edge beyond the
    package (``silhouettes._completed``). A texture stripe inside the package has yarn on both sides of it; a
    true silhouette has the wall between it and a neighbour's edge. Mean colour over the rows (raw pixels):
    the gap's and the inside strip's means must differ by more than the inside strip's own spread."""
    inward = 1 if side == 0 else -1
    located_x = np.interp(fit.y, located.y, located.x)
    gap = np.abs(located_x - fit.x)
    rows = (gap >= GAP_MIN_PX + 2 * GAP_MARGIN_PX)
    if rows.sum() < 0.5 * len(fit.y):
        return False
    # Per row: the gap between the two lines (lo .. hi), and a strip as wide just inside the side found.
    x = np.rint(fit.x[rows]).astype(np.int64)
    near_col, far_col = x - inward * GAP_MARGIN_PX, np.rint(located_x[rows]).astype(np.int64) + inward * GAP_MARGIN_PX
    lo, hi = np.minimum(near_col, far_col), np.maximum(near_col, far_col)
    start = x + inward * GAP_MARGIN_PX
    end = start + inward * (hi - lo)
    ilo, ihi = np.minimum(start, end), np.maximum(start, end)
    width = planes[0].shape[1]
    inside = (lo >= 0) & (ilo >= 0) & (hi < width) & (ihi < width)
    if inside.sum() < 0.5 * len(fit.y):
        return False
    y = fit.y[rows].astype(np.int64)[inside]
    g, i = _row_strips(planes, y, lo[inside], hi[inside]), _row_strips(planes, y, ilo[inside], ihi[inside])
    if float(np.linalg.norm(g.mean(axis=0) - i.mean(axis=0))) <= float(np.linalg.norm(i.std(axis=0))):
        return False
    return colour_step(planes, fit.x, fit.y) >= COMPLETED_MIN_STEP * colour_step(planes, located.x, located.y)


def _row_strips(planes: Sequence[NDArray[np.float32]], rows: NDArray[np.int64], lo: NDArray[np.int64],
                hi: NDArray[np.int64]) -> NDArray[np.float32]:
    """(N, planes) the pixels of columns ``lo[k] .. hi[k]`` of each row ``rows[k]``, row after row, one column per
    plane: what stacking each row's slices and concatenating them gives, gathered in one indexing per plane (issue
    11: the slices were 40 % of the completed-side test's time)."""
    counts = hi - lo + 1
    first = np.repeat(np.cumsum(counts) - counts, counts)  # each pixel's row's first index in the result
    cols = np.repeat(lo, counts) + (np.arange(int(counts.sum())) - first)
    at = np.repeat(rows, counts)
    return np.stack([p[at, cols] for p in planes], axis=1)


def colour_step(planes: Sequence[NDArray[np.float32]], x: FloatArray, y: FloatArray) -> float:
    """The median over rows of the colour difference across a line: the norm of the difference of the mean
    colours of the ``STEP_STRIP_PX`` columns either side of it, ``GAP_MARGIN_PX`` away (raw pixels, levels).
    A silhouette is a boundary of two materials, yarn and wall, and steps about as much as another such
    boundary (a neighbour's edge); a texture stripe inside the yarn steps a fraction of that (foreign sample
    c009: 0.55 for the package's side against a neighbour's edge, 0.08-0.24 for the stripes)."""
    width = planes[0].shape[1]
    cols = np.round(x).astype(np.int64)
    ok = (cols - GAP_MARGIN_PX - STEP_STRIP_PX >= 0) & (cols + GAP_MARGIN_PX + STEP_STRIP_PX < width)
    if not ok.any():
        return 0.0
    cols, rows = cols[ok], y[ok].astype(np.int64)
    offsets = np.arange(GAP_MARGIN_PX, GAP_MARGIN_PX + STEP_STRIP_PX)
    diffs = np.stack([p[rows[:, None], cols[:, None] + offsets].mean(axis=1)
                      - p[rows[:, None], cols[:, None] - offsets].mean(axis=1) for p in planes], axis=1)
    return float(np.median(np.linalg.norm(diffs, axis=1)))


def _both_sides(channels: Sequence[NDArray[np.float32]], rows: NDArray[np.int64],
                guesses: tuple[FloatArray, FloatArray], scan: tuple[int, int], eye: Eye, min_points: int,
                smear_px: int, shaded: bool = True
                ) -> tuple[list[list[SideFit]], list[Callable[[], list[SideFit]]]] | None:
    """Per side (left, right): its located lines and the function that adds its alternatives; None where a side
    has no line at all."""
    found: list[list[SideFit]] = []
    extend: list[Callable[[], list[SideFit]]] = []
    for side, guess in zip(("left", "right"), guesses, strict=True):
        fits, more = _side_fits(channels, rows, guess, side, scan, eye, min_points, smear_px, shaded)
        if not fits:  # nothing located on grey and colour: the alternatives are all there is
            fits = more()
            if not fits:
                return None
            more = fits.copy  # found already: not again when asked
        found.append(fits)
        extend.append(more)
    return found, extend


def bend_px(x: FloatArray, y: FloatArray, line: EdgeLine, parts: int = 4) -> float:
    """How far a side departs from its straight line, robustly (px): the range of the median residual
    over ``parts`` consecutive stretches of its rows. Straight sides give a few hundredths of a pixel;
    a side made of two straight pieces (a step: two packages merged, a sloughed layer), a curved one (a
    bulge) or one partly hidden shows its shape, while a few rows hijacked by clutter do not move a
    median.
    """
    if len(y) < 4 * parts:
        return 0.0
    order = np.argsort(y)
    resid = (x - (line.slope * (y - line.y_ref) + line.x_ref))[order]
    medians = [median(chunk) for chunk in np.array_split(resid, parts)]
    return max(medians) - min(medians)
