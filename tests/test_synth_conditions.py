"""The renderer's patrol conditions (``synth.Imaging``: motion smear, each eye's exposure, camera sharpening)
against what each does to a known image: a vertical step in linear light."""

from __future__ import annotations

import numpy as np
import pytest

from app.core.vision.tone import linear_light
from app.simulation.synth import Imaging, _finish

PLAIN = Imaging(blur_sigma_px=0.0, noise_sigma=0.0, jpeg_quality=None)
STEP_COLUMN = 40


def _step() -> np.ndarray:
    """(20, 80, 3) linear light: 0.05 left of column 40, 0.6 from it on."""
    img = np.full((20, 80, 3), 0.05)
    img[:, STEP_COLUMN:] = 0.6
    return img


def _row(imaging: Imaging, eye: int = 0) -> np.ndarray:
    out = _finish(_step(), imaging, np.random.default_rng(0), eye=eye)
    return out[10, :, 1].astype(float)


def test_defaults_leave_the_image_as_the_tone_curve_makes_it() -> None:
    row = _row(PLAIN)
    assert set(np.unique(row)) == {float(np.round(255 * (1.055 * 0.05 ** (1 / 2.4) - 0.055))),
                                   float(np.round(255 * (1.055 * 0.6 ** (1 / 2.4) - 0.055)))}


@pytest.mark.parametrize("length_px", [3, 6])
def test_motion_blur_smears_the_step_over_its_length_in_linear_light(length_px: int) -> None:
    imaging = Imaging(blur_sigma_px=0.0, noise_sigma=0.0, jpeg_quality=None, motion_blur_px=float(length_px))
    row = linear_light(_row(imaging))
    ramp = np.flatnonzero((row > 0.07) & (row < 0.58))
    # A box of that length centred on each column (odd: L taps, even: L + 1 with half-weight ends) leaves L - 1
    # or L columns between the plateaus.
    assert len(ramp) == (length_px - 1 if length_px % 2 else length_px)
    # Centred on the mid-exposure position, the smear leaves the step's mid level where it was in linear light:
    # between columns 39 and 40 (a smear that is not centred moves both eyes' silhouettes alike by half a pixel).
    assert abs(float(np.interp(0.325, row[30:50], np.arange(30, 50))) - (STEP_COLUMN - 0.5)) < 0.05


def test_each_eye_has_its_own_exposure() -> None:
    imaging = Imaging(blur_sigma_px=0.0, noise_sigma=0.0, jpeg_quality=None, exposure=(1.0, 0.5))
    left, right = linear_light(_row(imaging, eye=0)), linear_light(_row(imaging, eye=1))
    assert abs(float(left[-1]) - 0.6) < 0.005 and abs(float(right[-1]) - 0.3) < 0.005
    assert abs(float(right[0]) - 0.025) < 0.003


def test_sharpening_overshoots_on_both_sides_of_the_step() -> None:
    plain, sharp = _row(PLAIN), _row(Imaging(blur_sigma_px=0.0, noise_sigma=0.0, jpeg_quality=None, sharpen=0.8))
    assert sharp[STEP_COLUMN] > plain[STEP_COLUMN] + 10  # the bright side's halo
    assert sharp[STEP_COLUMN - 1] < plain[STEP_COLUMN - 1] - 10  # the dark side's
    assert sharp[5] == plain[5] and sharp[-5] == plain[-5]  # far from the step, nothing


def test_sheen_is_a_white_highlight_on_the_yarn_alone_and_off_by_default() -> None:
    """A package lit from the camera: the highlight stands where the surface faces the light and the eye (the
    package's middle column), and nothing else of the render changes; ``specular=0`` renders as before, bit for bit."""
    from dataclasses import replace

    from app.simulation.synth import Bobbin, Scene, hbvcam_truth, render_stereo

    cal = hbvcam_truth()
    bobbin = Bobbin((0.0, 0.0, 600.0), 60.0, 120.0, 20.0, 180.0, yarn_rgb=(0.3, 0.35, 0.5), texture_contrast=0.0)
    scene = Scene(bobbins=[bobbin], light_dir=(0.0, 0.0, -1.0), seed=1)
    imaging = Imaging(supersample=1, blur_sigma_px=0.0, noise_sigma=0.0, jpeg_quality=None)
    plain = render_stereo(cal, scene, imaging).left.astype(int)
    assert np.array_equal(plain, render_stereo(cal, replace(scene, specular=0.0), imaging).left.astype(int))
    shiny = render_stereo(cal, replace(scene, specular=0.4, shininess=30.0), imaging).left.astype(int)
    eye = cal.rectified().eye("left")  # its projection is into the raw image
    (u_mid, v_mid), (u_limb, _), (u_core, v_core) = eye.project(
        np.array([[0.0, 0.0, 540.0], [-58.0, 0.0, 584.5], [0.0, -75.0, 580.0]])).round().astype(int)
    # White, added in linear light: every channel 0.4 brighter there (measured 0.395-0.403), n . h = 1.
    added = linear_light(shiny[v_mid, u_mid].astype(float)) - linear_light(plain[v_mid, u_mid].astype(float))
    assert np.allclose(added, 0.4, atol=0.01)
    assert np.abs(shiny[v_mid, u_limb] - plain[v_mid, u_limb]).max() <= 2  # 75 deg round the package: none
    assert np.array_equal(shiny[v_core, u_core], plain[v_core, u_core])  # the core tube
    assert np.array_equal(shiny[:, :200], plain[:, :200])  # the wall
