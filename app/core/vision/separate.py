"""The colour combination that best tells the package from the wall beside one silhouette side (issue 10).

Why: grey is only one combination of the colour channels. Where the yarn and the wall differ in hue more
than in brightness (cream yarn on a grey wall, the foreign sample's c008), grey shows the silhouette as a
step of a few levels while the yarn's own texture, a few pixels inside, steps by fifteen; the side is then
located on a texture line 5-8 px inside the silhouette, in both eyes alike, and the radius comes out
several millimetres small. A single colour channel helps only where the hue difference happens to lie
along it.

So, per side, from samples of the package well inside the coarse outline and of the wall well outside it:

- Fisher's linear discriminant in linear light: ``w = S^-1 (mu_wall - mu_package)``, ``S`` the pooled
  within-class covariance (the yarn's texture and the wall's). ``w . c`` maximises the step between the
  classes relative to the texture, over every combination of the three channels, grey included.
- The discriminant only *aims* the search: the side is then located on grey (full-resolution luma) where
  grey shows a step there on most rows, because colour is subsampled in JPEG 4:2:0 and its steps are
  blurred and shifted by up to 0.7 px (c008's left sides). A side aimed on the discriminant is only an
  alternative to the one aimed on grey (``edges.measure_silhouette``); the other eye decides.
- The discriminant is a combination of *linear* light, so a step blurred by the optics stays a blurred
  step in it; it is written back through the sRGB curve as a plane of levels, so that the edge model
  (``edges``), which decodes levels to linear light, finds the step's centre unchanged.

A second combination is blind to the yarn's shading (``shading_invariant``): the component of the colour
orthogonal to the yarn's own colour direction. Shading scales a Lambertian surface's linear colour (the limb
of a package lit from the camera falls to the ambient level within a few pixels of its silhouette), so that
component is zero over the whole package however it is lit, and the wall's hue alone makes the step; a pixel
that mixes the two is the mixture's share of the wall, so the step's centre is the silhouette. It only
confirms the dark-limb model's move of a side (``limb.dark_limb_shift``), never locates one: being mostly chroma,
which JPEG keeps at half resolution, it scatters by about 1 px about the silhouette (bench.conditions, light from
the camera: docs/benchmarks.md).

Pure numpy; arrays are (H, W) float32 planes of levels (0-255) as ``planes.Planes`` gives them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.core.vision.tone import linear_light, srgb_levels

FloatArray = NDArray[np.float64]

STRIP_PX = (10, 22)  # samples this far inside / outside the coarse outline: clear of a coarse error of 8 px
MIN_SEPARATION = 2.0  # signal-to-texture ratio below which the discriminant shows no package beside a wall
PACKAGE_LIN, WALL_LIN = 0.15, 0.55  # linear-light levels the two classes are written at
RIDGE = 1e-6  # added to the covariance's diagonal: a flat wall has almost no texture in some direction


@dataclass(frozen=True)
class Separation:
    """How well grey and the best colour combination tell package from wall beside one side."""

    weights: FloatArray  # (3,) on the linear B, G, R channels
    package_level: float  # w . mean colour of the package samples
    wall_level: float  # ... and of the wall samples
    colour_snr: float  # |wall - package| / pooled texture sigma, along w
    grey_snr: float  # the same in grey levels, for comparison


def _strip(plane: NDArray[np.float32], rows: NDArray[np.int64], guess: FloatArray, outward: int,
           sign: int) -> FloatArray:
    """(len(rows) * k,) samples of ``plane`` on ``rows`` between STRIP_PX inside (sign -1) or outside
    (sign +1) the guess; columns clipped to the image."""
    h, w = plane.shape
    offs = np.arange(STRIP_PX[0], STRIP_PX[1] + 1)
    cols = np.round(guess).astype(np.int64)[:, None] + sign * outward * offs[None, :]
    cols = np.clip(cols, 0, w - 1)
    r = np.clip(rows, 0, h - 1)[:, None]
    return np.asarray(plane[r, cols], np.float64).ravel()


def _snr(inside: FloatArray, outside: FloatArray) -> float:
    pooled = np.sqrt(0.5 * (np.var(inside) + np.var(outside)))
    return float(abs(np.mean(outside) - np.mean(inside)) / max(pooled, 1e-9))


def _linear_strips(colour: Sequence[NDArray[np.float32]], rows: NDArray[np.int64], guess: FloatArray,
                   side: str) -> tuple[FloatArray, FloatArray] | None:
    """(package, wall) samples beside one side in linear light, (M, channels) each, from the strips ``STRIP_PX``
    inside and outside the coarse positions ``guess`` on ``rows``; None where the strips run off the image."""
    outward = -1 if side == "left" else 1
    w = colour[0].shape[1]
    if np.any(guess + outward * STRIP_PX[1] < 0) or np.any(guess + outward * STRIP_PX[1] > w - 1):
        return None
    inside = np.stack([linear_light(_strip(c, rows, guess, outward, -1)) for c in colour], axis=1)
    outside = np.stack([linear_light(_strip(c, rows, guess, outward, 1)) for c in colour], axis=1)
    return inside, outside


def separation(grey: NDArray[np.float32], colour: Sequence[NDArray[np.float32]], rows: NDArray[np.int64],
               guess: FloatArray, side: str) -> Separation | None:
    """The discriminant of package against wall beside one side, from coarse positions ``guess`` (N,) on
    ``rows`` (N,); ``colour``: the B, G, R planes. None where the strips run off the image."""
    samples = _linear_strips(colour, rows, guess, side)
    if samples is None:
        return None
    inside, outside = samples
    outward = -1 if side == "left" else 1
    grey_in, grey_out = _strip(grey, rows, guess, outward, -1), _strip(grey, rows, guess, outward, 1)
    mu_in, mu_out = inside.mean(axis=0), outside.mean(axis=0)
    pooled = 0.5 * (np.cov(inside, rowvar=False) + np.cov(outside, rowvar=False))
    pooled += RIDGE * np.eye(len(colour))
    weights = np.linalg.solve(pooled, mu_out - mu_in)
    p_in, p_out = inside @ weights, outside @ weights
    return Separation(weights, float(p_in.mean()), float(p_out.mean()), _snr(p_in, p_out), _snr(grey_in, grey_out))


def shading_invariant(colour: Sequence[NDArray[np.float32]], rows: NDArray[np.int64], guess: FloatArray,
                      side: str) -> Separation | None:
    """The colour combination orthogonal to the package's mean linear colour, aimed at the wall's (``w = mu_wall
    - (mu_wall . u) u``, ``u`` the package's unit colour), beside one side: zero on the package at any shading,
    the wall's hue difference elsewhere. ``colour_snr`` is its step over the pooled spread of the strips along
    it; ``grey_snr`` is not computed (0). None where the strips run off the image or the package is black."""
    samples = _linear_strips(colour, rows, guess, side)
    if samples is None:
        return None
    inside, outside = samples
    mu_in, mu_out = inside.mean(axis=0), outside.mean(axis=0)
    norm = float(np.linalg.norm(mu_in))
    if norm < 1e-4:
        return None
    u = mu_in / norm
    weights = mu_out - (mu_out @ u) * u
    p_in, p_out = inside @ weights, outside @ weights
    return Separation(weights, float(p_in.mean()), float(p_out.mean()), _snr(p_in, p_out), 0.0)


def separating_plane(colour: Sequence[NDArray[np.float32]], sep: Separation, rows: tuple[int, int],
                     columns: tuple[int, int]) -> NDArray[np.float32]:
    """(H, W) plane of levels holding ``sep``'s discriminant on ``rows`` and ``columns`` (first, last,
    inclusive; one row more either side, for the edge model's [1, 2, 1] row mean); zero elsewhere, where
    nobody looks.

    The package is written at ``PACKAGE_LIN`` and the wall at ``WALL_LIN`` in linear light, then encoded
    with the sRGB curve: the edge model decodes the plane back to this linear discriminant.
    """
    h, w = colour[0].shape
    y0, y1 = max(rows[0] - 1, 0), min(rows[1] + 2, h)
    x0, x1 = max(columns[0], 0), min(columns[1] + 1, w)
    lin = sum(wk * linear_light(c[y0:y1, x0:x1].astype(np.float64)) for wk, c in zip(sep.weights, colour, strict=True))
    t = (np.asarray(lin, np.float64) - sep.package_level) / (sep.wall_level - sep.package_level)
    plane = np.zeros((h, w), np.float32)
    plane[y0:y1, x0:x1] = srgb_levels(PACKAGE_LIN + (WALL_LIN - PACKAGE_LIN) * t)
    return plane
