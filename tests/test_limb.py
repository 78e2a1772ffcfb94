"""The dark-limb edge model (app/core/vision/limb.py) against analytic blurred profiles and a render."""

from __future__ import annotations

import numpy as np
import pytest

from app.core.vision.limb import OFFSETS_PX, edge_spread, fit_limb_edge, limb_dip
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
