"""The dark-limb edge model (app/core/vision/limb.py) against analytic blurred profiles and a render."""

from __future__ import annotations

import numpy as np
import pytest

from app.core.vision.limb import OFFSETS_PX, SHADED_OUTWARD_PX, dark_limb_shift, edge_spread, fit_limb_edge, limb_dip
from app.core.vision.localise import Roi
from app.core.vision.measure import BobbinMeasurement, measure_rois
from app.simulation.synth import Bobbin, Imaging, Scene, bobbin_roi, render_stereo
from tests import tolerances as tol

FINE = 0.01


def _blurred(edge_px: float, wall: float, inside, blur_px: float = 0.8) -> np.ndarray:
    """The profile at OFFSETS_PX (+ outwards) of a silhouette at ``edge_px``: ``wall`` outside,
    ``inside(s)`` at s px inside it, blurred by a Gaussian of ``blur_px``."""
    grid = np.arange(-12.0, 12.0, FINE)
    s = edge_px - grid  # distance inside the silhouette
    f = np.where(s > 0, inside(np.clip(s, 0, None)), wall)
    k = np.arange(-5 * blur_px, 5 * blur_px + FINE, FINE)
    g = np.exp(-0.5 * (k / blur_px) ** 2)
    blurred = np.convolve(f, g / g.sum(), mode="same")
    return np.interp(OFFSETS_PX, grid, blurred)


@pytest.mark.parametrize("edge_px", [1.0, 1.5, 2.0])
@pytest.mark.parametrize("blur_px", [0.7, 1.0])
@pytest.mark.parametrize("limb_level", [106.0, 110.0])
def test_a_dark_limb_is_found_where_it_leaves_the_wall(edge_px: float, blur_px: float, limb_level: float) -> None:
    """A limb on the terminator, below the wall's level (119) at the silhouette, then the shading rises by
    6 grey levels a pixel (as in the render of a bobbin at x = +200 mm). The located edge (offset 0) sits
    on the rise; the model finds the silhouette outside it."""
    profile = _blurred(edge_px, 119.0, lambda s: limb_level + 6.0 * s, blur_px)
    dip = limb_dip(profile)
    assert dip.is_dark_limb, dip
    fit = fit_limb_edge(profile)
    assert fit is not None and abs(fit[0] - edge_px) < tol.LIMB_FIT_PX, fit


def test_ordinary_and_sharpened_edges_are_left_alone() -> None:
    """A lit limb well above the wall shows no dip; a sharpening halo (a dip outside *and* an overshoot
    inside, as a camera's unsharp mask makes) is not taken for a dark limb."""
    def lit(s: np.ndarray) -> np.ndarray:
        return 170.0 + 6.0 * np.sqrt(s)

    step = _blurred(0.0, 119.0, lit)
    assert not limb_dip(step).is_dark_limb and limb_dip(step).depth < 0.5
    blurred_more = _blurred(0.0, 119.0, lit, blur_px=1.3)  # unsharp mask of about 1 px
    sharpened = step + 1.5 * (step - blurred_more)
    dip = limb_dip(sharpened)
    assert dip.depth > 1.0 and dip.halo and not dip.is_dark_limb, dip


def test_edge_spread_aligns_rows_to_the_located_edge() -> None:
    """A straight slanted edge at known sub-pixel columns: the median profile is the one row's profile."""
    h, w = 200, 120
    rows = np.arange(20, 180)
    true_x = 60.0 + 0.05 * (rows - 100)
    image = np.zeros((h, w), np.float32)
    for r in range(h):
        x_edge = 60.0 + 0.05 * (r - 100)
        cols = np.arange(w)
        image[r] = np.clip(cols - x_edge + 0.5, 0.0, 1.0) * 100.0 + 50.0  # wall (150) to the right
    profile = edge_spread(image, true_x, rows.astype(float), outward=1)
    assert np.all(np.diff(profile) >= -1e-9) and profile[0] == 50.0 and profile[-1] == 150.0
    crossing = float(np.interp(100.0, profile, OFFSETS_PX))
    assert abs(crossing) < 0.1, crossing  # the rows' edges line up at offset 0


def test_off_axis_bobbin_on_the_terminator(true_calibration) -> None:
    """x = +250 mm at 640 mm under the renderer's light from the left: both eyes' limbs lie on the light's
    terminator. Before the dark-limb model the radius read 0.59 mm small."""
    bobbin = Bobbin((250.0, 0.0, 640.0), 40.0, 150.0, 19.0, 190.0)
    render = render_stereo(true_calibration, Scene([bobbin], seed=5), Imaging(supersample=2, jpeg_quality=90))
    m = measure_rois(render.left, render.right, true_calibration, [Roi(*bobbin_roi(bobbin, true_calibration))])[0]
    assert isinstance(m, BobbinMeasurement), m
    assert abs(m.radius_mm - 40.0) < tol.OFFAXIS_MM, m.radius_mm
    assert abs(m.radius_mm - 40.0) < 3 * m.uncertainty_mm + 0.05  # the reported uncertainty covers it


def _limb_image(edge_col: float, wall: float, inside, blur_px: float = 0.8, h: int = 120, w: int = 140) -> np.ndarray:
    """(h, w) rows of one silhouette at column ``edge_col``, the package to the left (``inside(s)`` at s px inside
    it), ``wall`` to the right, blurred by a Gaussian of ``blur_px``."""
    grid = np.arange(0.0, w, FINE)
    s = edge_col - grid
    f = np.where(s > 0, inside(np.clip(s, 0, None)), wall)
    k = np.arange(-5 * blur_px, 5 * blur_px + FINE, FINE)
    g = np.exp(-0.5 * (k / blur_px) ** 2)
    row = np.interp(np.arange(w), grid, np.convolve(f, g / g.sum(), mode="same"))
    return np.tile(row, (h, 1)).astype(np.float32)


@pytest.mark.parametrize("edge_px", [1.0, 1.5, 2.0])
@pytest.mark.parametrize("rise", ["sqrt", "sqrt and linear"])
def test_a_limb_as_dark_as_the_wall_moves_only_on_the_shading_blind_plane_s_word(edge_px: float, rise: str) -> None:
    """Light from the camera: the limb falls to the wall's own level at the silhouette (no dip), and the shading
    rises as sqrt(s) inside, so the located edge sits ``edge_px`` inside on the rise. The limb model finds the
    silhouette, but is trusted only where the plane blind to shading puts the side as far out."""
    def inside(s: np.ndarray) -> np.ndarray:
        return 119.0 + 14.0 * np.sqrt(s) if rise == "sqrt" else 117.0 + 10.0 * np.sqrt(s) + 2.0 * s

    image = _limb_image(70.0, 119.0, inside)
    y = np.arange(10, 110).astype(float)
    x = np.full(len(y), 70.0 - edge_px)
    assert not limb_dip(edge_spread(image, x, y, 1)).is_dark_limb
    assert dark_limb_shift(image, x, y, 1) == 0.0  # no dip, no word: left alone
    assert abs(dark_limb_shift(image, x, y, 1, lambda: edge_px) - edge_px) < tol.LIMB_FIT_PX
    assert dark_limb_shift(image, x, y, 1, lambda: 0.5 * SHADED_OUTWARD_PX) == 0.0  # the blind plane disagrees
    assert dark_limb_shift(image, x, y, 1, lambda: None) == 0.0  # no hue to tell yarn from wall


def test_an_ordinary_edge_is_left_alone_whatever_the_blind_plane_says() -> None:
    """A step located at the silhouette: the model does not move it out, so the blind plane is not asked."""
    image = _limb_image(70.0, 119.0, lambda s: 170.0 + 6.0 * np.sqrt(s))
    y = np.arange(10, 110).astype(float)
    x = np.full(len(y), 70.0)
    asked: list[bool] = []

    def blind() -> float:
        asked.append(True)
        return 2.0

    assert dark_limb_shift(image, x, y, 1, blind) == 0.0
    assert not asked


def test_a_bobbin_lit_from_the_camera_is_read_soundly(true_calibration) -> None:
    """A lamp beside the camera darkens both limbs to the ambient level, about the wall's: no dip shows, and the
    right eye's sides sat 1.1 px inside on the shading's rise, the eyes disagreed and the reading came out 0.20 mm
    small and flagged ``left_right_disagree`` (bench.conditions' lab scene 303, light from the camera). With the
    shading-blind plane's word the limb model moves them out: a sound reading within the off-axis tolerance."""
    from dataclasses import replace

    from app.core.vocabulary import UNSOUND
    from app.simulation.synth import bench_scene

    rng = np.random.default_rng(303)  # bench.conditions' draw for seed 303
    radius, distance = float(rng.uniform(35, 110)), float(rng.uniform(480, 820))
    scene, imaging = bench_scene("lab", radius, distance, seed=303)
    scene = replace(scene, light_dir=(0.0, 0.0, -1.0))
    render = render_stereo(true_calibration, scene, imaging)
    roi = Roi(*bobbin_roi(scene.bobbins[0], true_calibration))
    m = measure_rois(render.left, render.right, true_calibration, [roi])[0]
    assert isinstance(m, BobbinMeasurement), m
    assert not UNSOUND & set(m.flags), m.flags
    assert abs(m.radius_mm - radius) < tol.OFFAXIS_MM, (m.radius_mm, radius)
