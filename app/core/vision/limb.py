"""A silhouette whose limb is as dark as the wall behind it, found from the edge's mean profile.

Why (bench/offaxis.py, docs/benchmarks.md): where the view ray grazes a limb that the light barely
reaches (off-axis, with light from the side or from the camera), the limb is about as dark as the wall
behind it, or darker, and just inside it the shading rises steeply as the surface turns towards the
light. The blurred-step model of ``edges`` then takes the rise for the step and puts the edge 1-2.6 px
inside the silhouette: a bobbin 200 mm off-axis at 640 mm read up to 0.6 mm small, confidently. Where
the limb is darker than the wall, the true silhouette shows as a dip of inverted polarity just outside
the located edge, a few grey levels deep, which one row's noise hides but the median of some hundred
rows shows clearly; where it is as dark, only the start of the rise marks it.

So, per side, after the per-row edges:

1. ``edge_spread``: the median profile across the edge over all its rows, sampled relative to a smooth
   curve through the located edge points (so the rows line up to a fraction of a pixel).
2. ``fit_limb_edge``: that profile fitted as a blurred wall level outside and ``a + b s + c sqrt(s)``
   inside (s: the distance inside the silhouette; a Lambertian cylinder's shading near its limb, the
   normal turning as sqrt(2 s / R)), by a grid over edge position and blur, each grid point a linear
   least-squares projection (precomputed bases: 0.4 ms a side).
3. The fit replaces the located edge only where the profile shows the step model has failed:
   ``limb_dip`` finds a dip beyond the wall's level just outside the edge (at least a grey level and 5 %
   of the step, and not mirrored by an overshoot inside, which would be a camera's sharpening halo).
   Elsewhere the step model stands: on ordinary edges it is within 0.1 px of the analytic silhouette,
   where the limb model scatters by up to 0.35 px. (Trusting the fit also where it merely put the
   silhouette 0.6 px further out helped the off-axis benchmark more, but moved three cluttered Table 1
   scenes by 0.2-0.33 mm the wrong way; positive evidence of a dark limb is required instead.)

On the off-axis benchmark (54 renders, three lights) this takes the radius MAE from 0.120 to 0.092 mm and
the worst error from 0.68 to 0.43 mm; sides that are as dark as the wall with no dip stay up to 2.6 px
inside (figures in docs/benchmarks.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.core.vision.kernels import median

FloatArray = NDArray[np.float64]

OFFSETS_PX = np.arange(-5.0, 5.0 + 1e-9, 0.25)  # across the edge, + outwards (towards the wall)
WALL_FROM_PX = 3.0  # the wall's level: the profile from this far outside the located edge
DIP_WINDOW_PX = (-0.5, 3.0)  # where a dark limb's dip lies, relative to the located edge
DIP_MIN = 1.0  # grey levels: a dip must be at least this deep ...
DIP_MIN_FRACTION = 0.05  # ... and this fraction of the step
SEARCH_PX = 2.5  # the silhouette is searched this far either side of the located edge
# A limb as dark as the wall shows no dip (light from the camera darkens both limbs to the ambient level, the
# wall's level or near it): the limb model is then trusted only where it moves the side at least this far out
# and the plane blind to the yarn's shading (``separate.shading_invariant``) puts the side that far out too.
# Either cue alone misleads: the model alone moved cluttered Table 1 scenes (module docstring), and the blind
# plane, mostly chroma that JPEG keeps at half resolution, scatters by about 1 px about the silhouette.
SHADED_OUTWARD_PX = 0.6
_FINE_PX = 0.05
_BLURS_PX = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.4)  # Gaussian sigma: optics, pixel area, JPEG, row alignment


def edge_spread(channel: NDArray[np.float32], x: FloatArray, y: FloatArray, outward: int) -> FloatArray:
    """(len(OFFSETS_PX),) median profile across an edge.

    ``x``, ``y``: (N,) raw edge points of one side (whole-number rows); ``outward``: +1 when the wall is
    at larger x. Each row is sampled (the [1, 2, 1] mean of three rows, linear between columns) at
    OFFSETS_PX from a quadratic through the points: raw silhouettes bend slightly with the lens distortion,
    and the curve keeps one row's noise from blurring the profile.
    """
    h, w = channel.shape
    order = 2 if len(y) > 8 else 1
    curve = np.polyval(np.polyfit(y, x, order), y)
    rows = np.clip(y.astype(np.int64), 1, h - 2)
    xs = curve[:, None] + outward * OFFSETS_PX[None, :]
    x0 = np.clip(np.floor(xs).astype(np.int64), 0, w - 2)
    frac = xs - x0

    def at(cols: NDArray[np.int64]) -> FloatArray:
        r = rows[:, None]
        return (channel[r - 1, cols] + 2.0 * channel[r, cols] + channel[r + 1, cols]).astype(np.float64) / 4.0

    samples = at(x0) * (1.0 - frac) + at(x0 + 1) * frac
    return np.asarray(np.median(samples, axis=0), np.float64)


@dataclass(frozen=True)
class Dip:
    depth: float  # grey levels beyond the wall's level, on the far side from the package
    step: float  # grey levels between the package just inside and the wall
    halo: bool  # mirrored by an overshoot inside: a sharpening halo, not a dark limb

    @property
    def is_dark_limb(self) -> bool:
        return not self.halo and self.depth >= max(DIP_MIN, DIP_MIN_FRACTION * self.step)


def limb_dip(profile: FloatArray) -> Dip:
    """The dip of a profile from ``edge_spread`` just outside its located edge (offset 0)."""
    o = OFFSETS_PX
    wall = median(profile[o >= WALL_FROM_PX])
    inner = median(profile[(o >= -3.5) & (o <= -2.5)])
    polarity = 1.0 if inner >= wall else -1.0  # +1: the package is brighter than the wall
    window = (o >= DIP_WINDOW_PX[0]) & (o <= DIP_WINDOW_PX[1])
    beyond = -polarity * (profile[window] - wall)
    deepest = int(np.argmax(beyond))
    depth, at_dip = float(beyond[deepest]), float(o[window][deepest])
    # A camera's sharpening halo is a dip outside an edge mirrored by an overshoot inside it, above the
    # trend of the package further in. A dark limb's shading just rises along that trend.
    far = o <= -3.5
    mirror = -max(at_dip, 0.5)
    trend = float(np.polyval(np.polyfit(o[far], profile[far], 1), mirror))
    overshoot = polarity * (float(np.interp(mirror, o, profile)) - trend)
    halo = overshoot > max(DIP_MIN, 0.5 * depth)
    return Dip(depth, abs(inner - wall), halo)


def _basis(blur_px: float) -> FloatArray:
    """(len(S), 4) the blurred model's basis over the fine grid S: wall, limb level, s, sqrt(s)."""
    s = _S
    inside = (s < 0).astype(np.float64)
    depth = np.clip(-s, 0.0, None)
    cols = (1.0 - inside, inside, depth * inside, np.sqrt(depth) * inside)
    k = np.arange(-int(4 * blur_px / _FINE_PX) - 1, int(4 * blur_px / _FINE_PX) + 2) * _FINE_PX
    g = np.exp(-0.5 * (k / blur_px) ** 2)
    g /= g.sum()
    return np.stack([np.convolve(c, g, mode="same") for c in cols], axis=1)


_S = np.arange(-(OFFSETS_PX[-1] + SEARCH_PX + 3.0), OFFSETS_PX[-1] + SEARCH_PX + 3.0 + 1e-9, _FINE_PX)
_SHIFTS = np.arange(-SEARCH_PX, SEARCH_PX + 1e-9, _FINE_PX)


def _design_bases() -> FloatArray:
    """(blurs, shifts, K, 4) orthonormal bases of the model's design matrix at every blur and edge shift:
    the model is linear in its levels, so for each grid point the best fit is a projection."""
    idx = np.round((OFFSETS_PX[None, :] - _SHIFTS[:, None] - _S[0]) / _FINE_PX).astype(np.int64)  # (E, K)
    out = np.empty((len(_BLURS_PX), len(_SHIFTS), len(OFFSETS_PX), 4))
    for i, blur in enumerate(_BLURS_PX):
        q, _ = np.linalg.qr(_basis(blur)[idx])  # batched over the shifts
        out[i] = q
    return out


_Q = _design_bases()


def fit_limb_edge(profile: FloatArray) -> tuple[float, float] | None:
    """(edge offset px, + outwards, blur sigma px) of the blurred limb model best fitting ``profile``, or
    None when the best edge lies at the end of the search (the model does not describe this edge)."""
    # rss = |p|^2 - |Q^T p|^2 with Q an orthonormal basis of each design matrix (precomputed: _Q).
    rss = float(profile @ profile) - np.einsum("bekp,k->bep", _Q, profile) ** 2 @ np.ones(4)
    i, j = np.unravel_index(int(np.argmin(rss)), rss.shape)
    if j == 0 or j == len(_SHIFTS) - 1:
        return None
    # A parabola through the best grid step and its neighbours: the edge to a fraction of the step.
    a, b, c = rss[i, j - 1], rss[i, j], rss[i, j + 1]
    curvature = a - 2.0 * b + c
    frac = 0.5 * (a - c) / curvature if curvature > 0 else 0.0
    return float(_SHIFTS[j] + np.clip(frac, -0.5, 0.5) * _FINE_PX), _BLURS_PX[i]


def dark_limb_shift(channel: NDArray[np.float32], x: FloatArray, y: FloatArray, outward: int,
                    confirm: Callable[[], float | None] | None = None) -> float:
    """How far (px, + outwards) the silhouette lies from the located edge points; 0.0 unless the profile
    shows a dark limb (see the module docstring), or, with ``confirm``, the limb model puts the silhouette at
    least ``SHADED_OUTWARD_PX`` further out and ``confirm()`` (where the side lies on a plane blind to the yarn's
    shading, px outwards of the points) says so too."""
    if len(x) < 8:
        return 0.0
    profile = edge_spread(channel, x, y, outward)
    dark = limb_dip(profile).is_dark_limb
    if not dark and confirm is None:
        return 0.0
    fit = fit_limb_edge(profile)
    if fit is None:
        return 0.0
    if dark:
        return fit[0]
    if fit[0] < SHADED_OUTWARD_PX:
        return 0.0
    seen = confirm() if confirm is not None else None
    return fit[0] if seen is not None and seen >= SHADED_OUTWARD_PX else 0.0
