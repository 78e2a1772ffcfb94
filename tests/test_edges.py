"""The silhouette step model (app/core/vision/edges.py) on analytic steps: a straight silhouette between two flat
plateaus, drawn in linear light (8x8 supersampled), blurred by the optics and smeared along the rows as a moving
camera smears it, then encoded by the sRGB tone curve with sensor noise. The truth is the silhouette's column."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from app.core.vision.edges import WIDE_STEP_PX, SideFit, find_edge_points, fit_edge_line, wide_offsets
from app.core.vision.tone import linear_light, srgb_levels
from app.simulation.synth import Imaging, _finish
from tests import tolerances as tol

H, W, SUB = 200, 200, 8
ROWS = np.arange(10, 190)


def _silhouette_x(rows: np.ndarray) -> np.ndarray:
    return 100.3 + 0.02 * (rows - 100.0)  # slightly sloped, so that every sub-pixel phase occurs


def _image(smear_px: int, seed: int) -> np.ndarray:
    """Wall (0.08 linear) left of the silhouette, yarn (0.40) right of it; pixel i covers [i - 0.5, i + 0.5)."""
    fine = (np.arange(W * SUB) + 0.5) / SUB - 0.5
    lin = np.where(fine[None, :] < _silhouette_x(np.arange(H))[:, None], 0.08, 0.40).reshape(H, W, SUB).mean(axis=2)
    lin = cv2.GaussianBlur(lin, (0, 0), 0.8)
    if smear_px:  # the renderer's smear (synth.Imaging.motion_blur_px), back to linear light for the noise below
        levels = _finish(np.repeat(lin[..., None], 3, axis=2), Imaging(blur_sigma_px=0.0, noise_sigma=0.0,
                         jpeg_quality=None, motion_blur_px=float(smear_px)), np.random.default_rng(0))
        lin = linear_light(levels[..., 1].astype(float))
    rng = np.random.default_rng(seed)
    return np.clip(srgb_levels(lin) + rng.normal(0.0, 1.5, lin.shape), 0, 255).astype(np.float32)


def _located(smear_px: int, seed: int, offsets: np.ndarray | None = None) -> tuple[float, float, int]:
    """(mean offset px, scatter px, measured step width px) of the second pass about a guess 1 px off at most."""
    guess = _silhouette_x(ROWS) + np.random.default_rng(seed + 100).uniform(-1.0, 1.0, len(ROWS))
    edge = find_edge_points(_image(smear_px, seed), ROWS, guess, "left", offsets=offsets, smear=True)
    off = edge.x - _silhouette_x(edge.y)
    assert len(off) > 0.7 * len(ROWS)
    return float(np.mean(off)), float(np.std(off)), edge.width_px


@pytest.mark.parametrize("seed", [0, 1])
def test_a_sharp_step_is_located_with_the_default_samples(seed: int) -> None:
    mean, scatter, width = _located(0, seed)
    assert width < WIDE_STEP_PX
    assert abs(mean) < tol.STEP_SHARP_MEAN_PX and scatter < tol.STEP_SHARP_SCATTER_PX


@pytest.mark.parametrize("smear_px", [6, 8])
@pytest.mark.parametrize("seed", [0, 1])
def test_a_smeared_step_is_measured_wide_and_located_with_samples_beyond_its_ramp(smear_px: int, seed: int) -> None:
    """A 6-8 px smear: with the default samples the rows land anywhere on the ramp (0.3-0.9 px off on average,
    scattered by 0.7-1.9 px); with the samples moved out by the step's measured width, near the silhouette."""
    _, default_scatter, width = _located(smear_px, seed)
    assert width >= WIDE_STEP_PX
    mean, scatter, _ = _located(smear_px, seed, wide_offsets(width))
    assert abs(mean) < tol.STEP_SMEARED_MEAN_PX and scatter < tol.STEP_SMEARED_SCATTER_PX, (mean, scatter)
    assert scatter < 0.6 * default_scatter


def test_wide_samples_are_the_default_ones_below_the_wide_width() -> None:
    assert np.array_equal(wide_offsets(WIDE_STEP_PX - 1), wide_offsets(2))
    assert wide_offsets(6).tolist() == [5, 6, 7]


def _neighbour_wall_yarn() -> list[np.ndarray]:
    """Three colour planes, rows 0-299: a pink neighbour up to x = 100, green wall to 125, yellow yarn with a
    darker stripe every 12 px from there."""
    bgr = np.zeros((300, 400, 3), np.float32)
    bgr[:, :100] = (180, 120, 220)
    bgr[:, 100:125] = (100, 140, 100)
    bgr[:, 125:] = (60, 200, 230)
    bgr[:, 131::12] -= 40
    return [bgr[:, :, c] for c in range(3)]


def _fit_at(x: float) -> SideFit:
    y = np.arange(20.0, 280.0)
    line = fit_edge_line(np.full(len(y), x) + 0.01 * np.sin(y), y, floor_px=0.25)
    assert line is not None
    return SideFit(line, np.full(len(y), x), y, np.zeros((2, 2), np.float32))


def test_a_side_completed_inside_a_neighbour_s_edge_has_wall_between_them() -> None:
    """``edges._beside_is_background``: the located left side on the neighbour's edge (x = 100) and the one found
    at the package (125) have wall between them, another colour than the yarn inside: the completion stands.
    Found on a texture stripe inside the yarn (143) with the located side on the package (125), yarn lies on
    both sides: it does not."""
    from app.core.vision.edges import _beside_is_background

    planes = _neighbour_wall_yarn()
    assert _beside_is_background(planes, _fit_at(125.0), _fit_at(100.0), side=0)
    assert not _beside_is_background(planes, _fit_at(143.0), _fit_at(125.0), side=0)
    assert not _beside_is_background(planes, _fit_at(102.0), _fit_at(100.0), side=0)  # too near to look at


def test_a_silhouette_steps_like_a_neighbour_s_edge_and_a_stripe_does_not() -> None:
    """``edges.colour_step``: across the wall-yarn boundary and the neighbour-wall boundary the mean colours
    differ by about as much (each a boundary of two materials); across a texture stripe by a fraction."""
    from app.core.vision.edges import COMPLETED_MIN_STEP, colour_step

    planes = _neighbour_wall_yarn()
    y = np.arange(20.0, 280.0)
    def step_at(x: float) -> float:
        return colour_step(planes, np.full(len(y), x), y)

    silhouette, neighbour, stripe = step_at(125.0), step_at(100.0), step_at(155.0)
    assert silhouette >= COMPLETED_MIN_STEP * neighbour and silhouette > 100.0
    assert stripe < COMPLETED_MIN_STEP * neighbour
