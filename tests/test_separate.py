"""Sides that differ from the wall in hue, not brightness (app/core/vision/separate.py, edges' side alternatives),
against an analytic silhouette drawn in linear light.

Cream yarn on a grey wall of about the same grey level, with the yarn's texture squeezed into a stripe
parallel to each silhouette a few pixels inside it (as near a package's limb): on grey the stripe steps
more than the silhouette does. The discriminant plane must show the silhouette, and one of each side's
alternatives must lie on it.
"""

from __future__ import annotations

import cv2
import numpy as np

from app.core.vision.camera import Eye
from app.core.vision.edges import measure_silhouette
from app.core.vision.measure import Planes
from app.core.vision.separate import separating_plane, separation, shading_invariant
from app.core.vision.tone import linear_light, srgb_levels
from tests import tolerances as tol

H, W = 240, 200
EDGES_PX = (50.3, 150.6)  # left and right silhouette, raw columns
STRIPE_IN_PX = 6.0  # the texture stripe lies this far inside each silhouette
WALL_BGR = (150.0, 150.0, 150.0)
YARN_BGR = (105.0, 162.0, 178.0)  # cream: about the wall's grey level (0.114 B + 0.587 G + 0.299 R = 160)


def _coverage(x0: float, x1: float) -> np.ndarray:
    """(W,) fraction of each pixel column between x0 and x1 (pixel centres at integers)."""
    left = np.arange(W) - 0.5
    return np.clip(np.minimum(left + 1.0, x1) - np.maximum(left, x0), 0.0, 1.0)


def _image(seed: int = 3) -> np.ndarray:
    inside = _coverage(*EDGES_PX)
    stripes = _coverage(EDGES_PX[0] + STRIPE_IN_PX, EDGES_PX[0] + STRIPE_IN_PX + 2.0) + \
        _coverage(EDGES_PX[1] - STRIPE_IN_PX - 2.0, EDGES_PX[1] - STRIPE_IN_PX)
    planes = []
    for wall, yarn in zip(WALL_BGR, YARN_BGR, strict=True):
        lw, ly = linear_light(np.array(wall)), linear_light(np.array(yarn))
        row = lw * (1.0 - inside) + ly * inside * (1.0 - 0.45 * stripes)  # a dark stripe in the yarn
        planes.append(np.tile(row, (H, 1)))
    lin = np.stack(planes, axis=2).astype(np.float32)
    lin = cv2.GaussianBlur(lin, (0, 0), 0.8)  # the optics blur linear light
    noise = np.random.default_rng(seed).normal(0.0, 0.8, lin.shape)
    return np.clip(np.round(srgb_levels(lin) + noise), 0, 255).astype(np.uint8)


def _offsets(x: np.ndarray, truth: float) -> float:
    return float(np.median(x - truth))


def test_the_discriminant_separates_a_hue_edge_that_grey_barely_shows() -> None:
    planes = Planes(_image())
    rows = np.arange(20, H - 20, dtype=np.int64)
    guess = np.full(len(rows), EDGES_PX[1] - 3.0)
    sep = separation(planes[0], planes[1:4], rows, guess, "right")
    assert sep is not None
    assert sep.colour_snr > 3.0 * sep.grey_snr, sep
    assert sep.colour_snr > 5.0, sep


def test_one_alternative_of_each_side_lies_on_the_silhouette() -> None:
    """On grey the stripe wins each side; an alternative (outside it, or on the discriminant) is the
    silhouette, to the tolerance of located sides."""
    planes = Planes(_image())
    rows = np.arange(20, H - 20, dtype=np.int64)
    M = np.array([[1500.0, 0.0, W / 2], [0.0, 1500.0, H / 2], [0.0, 0.0, 1.0]])
    P = np.hstack([M, np.zeros((3, 1))])
    guess_l, guess_r = np.full(len(rows), EDGES_PX[0] + 3.0), np.full(len(rows), EDGES_PX[1] - 3.0)
    eye = Eye("left", M, np.zeros(5), np.zeros(3), np.zeros(3), np.eye(3), P)
    sil = measure_silhouette(planes, rows, guess_l, guess_r, eye, outline_px=8)
    assert sil is not None
    for k, truth in enumerate(EDGES_PX):
        offsets = [_offsets(fit.x, truth) for fit in sil.alternatives[k]]
        assert abs(abs(offsets[0]) - STRIPE_IN_PX) < 1.5, offsets  # grey located the stripe: the case at issue
        assert min(abs(o) for o in offsets) < tol.SIDE_ALTERNATIVE_PX, (k, offsets)


def test_the_shading_blind_plane_is_flat_over_a_shaded_package() -> None:
    """Cream yarn whose limb is shaded down to a third of its brightness (light from the camera), on a grey wall:
    every level of the yarn is the same colour scaled, so the plane orthogonal to it is flat over the package
    and steps only at the silhouette, where grey steps little and late."""
    inside = _coverage(*EDGES_PX)
    centre, half = 0.5 * sum(EDGES_PX), 0.5 * (EDGES_PX[1] - EDGES_PX[0])
    cos = np.sqrt(np.clip(1.0 - ((np.arange(W) - centre) / half) ** 2, 0.0, 1.0))
    shading = 0.3 + 0.7 * cos  # ambient plus Lambert, the normal turning away towards each limb
    planes = []
    for wall, yarn in zip(WALL_BGR, YARN_BGR, strict=True):
        lw, ly = linear_light(np.array(wall)), linear_light(np.array(yarn))
        planes.append(np.tile(lw * (1.0 - inside) + ly * shading * inside, (H, 1)))
    lin = cv2.GaussianBlur(np.stack(planes, axis=2).astype(np.float32), (0, 0), 0.8)
    image = np.clip(np.round(srgb_levels(lin)), 0, 255).astype(np.uint8)
    p = Planes(image)
    rows = np.arange(20, H - 20, dtype=np.int64)
    guess = np.full(len(rows), EDGES_PX[1] - 3.0)
    sep = shading_invariant(p[1:4], rows, guess, "right")
    assert sep is not None and sep.colour_snr > 5.0, sep
    plane = separating_plane(p[1:4], sep, (20, H - 21), (0, W - 1))
    row = linear_light(plane[H // 2].astype(np.float64))
    package = row[int(EDGES_PX[0]) + 3:int(EDGES_PX[1]) - 2]  # all of it, the shaded limbs included
    wall = row[int(EDGES_PX[1]) + 4:]
    assert np.ptp(package) < 0.1 * (wall.mean() - package.mean()), (np.ptp(package), wall.mean(), package.mean())
    half_level = 0.5 * (package.mean() + wall.mean())
    crossing = float(np.interp(half_level, row[int(EDGES_PX[1]) - 3:int(EDGES_PX[1]) + 4],
                               np.arange(int(EDGES_PX[1]) - 3, int(EDGES_PX[1]) + 4)))
    assert abs(crossing - EDGES_PX[1]) < tol.LIMB_FIT_PX, crossing
