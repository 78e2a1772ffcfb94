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
