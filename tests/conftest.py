"""Shared fixtures: paths to the shared real data, and rendered scenes cached per session."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
OPENCV_CALIB = SHARED / "data" / "opencv-stereo-calib"


@pytest.fixture(scope="session")
def opencv_calib_dir() -> Path:
    if not OPENCV_CALIB.is_dir():
        pytest.skip(f"shared calibration data not found at {OPENCV_CALIB}")
    return OPENCV_CALIB


@pytest.fixture(scope="session")
def true_calibration():
    from app.vision.synth import hbvcam_truth

    return hbvcam_truth().rectified()


@pytest.fixture(scope="session")
def estimated_calibration(true_calibration):
    """The camera as a user would have it: calibrated from rendered chessboards, not the truth."""
    from app.vision.calibrate import calibrate_stereo
    from app.vision.synth import chessboard_poses, render_chessboard_pair

    views = []
    for i, (R, origin) in enumerate(chessboard_poses(10, seed=77)):
        left, right = render_chessboard_pair(true_calibration, R, origin, seed=i)
        views.append((f"b{i}", left, right))
    return calibrate_stereo(views, (9, 6), 25.0).calibration.rectified()


@pytest.fixture(scope="session")
def demo_render(true_calibration):
    from app.vision.synth import demo_scene, render_stereo

    scene = demo_scene(1)
    return scene, render_stereo(true_calibration, scene)
