"""Calibration on real camera data: OpenCV's stereo sample pairs against OpenCV's own reference output."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from app.core.vision.calibrate import calibrate_stereo
from app.core.vision.camera import load_calibration, save_calibration


def _pairs(d: Path) -> list[tuple[str, np.ndarray, np.ndarray]]:
    views = []
    for left in sorted(d.glob("left*.jpg")):
        right = d / left.name.replace("left", "right")
        views.append((left.stem.replace("left", ""), cv2.imread(str(left), 0), cv2.imread(str(right), 0)))
    return views


@pytest.fixture(scope="module")
def reference(opencv_calib_dir: Path):
    return load_calibration(opencv_calib_dir / "reference-intrinsics.yml",
                            opencv_calib_dir / "reference-extrinsics.yml")


def test_zhang_on_real_pairs_matches_reference(opencv_calib_dir: Path, reference) -> None:
    lines: list[str] = []
    result = calibrate_stereo(_pairs(opencv_calib_dir), board=(9, 6), square_mm=1.0, progress=lines.append)
    assert result.rms_px < 0.5
    t_ref = np.linalg.norm(reference.T)
    assert abs(np.linalg.norm(result.calibration.T) - t_ref) / t_ref < 0.01
    # One progress line per view, and every view is accounted for.
    assert sum(line.startswith("view ") for line in lines) == 13
    assert len(result.views) == 13
    assert all(v.rms_px is not None for v in result.views)
    assert np.all([v.rms_px < 0.6 for v in result.views if v.used])


def test_reference_files_read_and_rectify(reference, opencv_calib_dir: Path) -> None:
    assert reference.D1.size == 14 and reference.D2.size == 14
    assert reference.image_size is None  # the sample files do not record it
    cal = reference.with_image_size((640, 480)).rectified()
    left = cv2.imread(str(opencv_calib_dir / "left01.jpg"), 0)
    right = cv2.imread(str(opencv_calib_dir / "right01.jpg"), 0)
    from app.core.vision.calibrate import find_corners

    c_l, c_r = find_corners(left, (9, 6)), find_corners(right, (9, 6))
    assert c_l is not None and c_r is not None
    r = cal.rect
    rl = cv2.undistortPoints(c_l, cal.M1, cal.D1, R=r.R1, P=r.P1).reshape(-1, 2)
    rr = cv2.undistortPoints(c_r, cal.M2, cal.D2, R=r.R2, P=r.P2).reshape(-1, 2)
    # Rectified: corresponding corners share a row, to a fraction of a pixel.
    assert np.max(np.abs(rl[:, 1] - rr[:, 1])) < 1.0
    assert np.mean(np.abs(rl[:, 1] - rr[:, 1])) < 0.3
    # Each eye maps the same way (exact, iterated), and back to its raw pixels.
    for eye, corners, ref in zip(cal.eyes(), (c_l, c_r), (rl, rr), strict=True):
        raw = corners.reshape(-1, 2).astype(np.float64)
        x, y = eye.rectify(raw[:, 0], raw[:, 1])
        assert np.max(np.hypot(x - ref[:, 0], y - ref[:, 1])) < 0.02, eye.name
        bx, by = eye.unrectify(x, y)
        assert np.max(np.hypot(bx - raw[:, 0], by - raw[:, 1])) < 1e-3, eye.name
    assert np.linalg.norm(cal.eye("right").centre_mm) == pytest.approx(cal.baseline_mm)
    with pytest.raises(ValueError, match="'left' or 'right'"):
        cal.eye("middle")
    # And the whole-image rectification maps are usable.
    m1x, m1y = cv2.initUndistortRectifyMap(cal.M1, cal.D1, r.R1, r.P1, (640, 480), cv2.CV_32FC1)
    rect = cv2.remap(left, m1x, m1y, cv2.INTER_LINEAR)
    assert rect.shape == left.shape and rect.std() > 10


def test_save_and_load_round_trip(tmp_path: Path, reference) -> None:
    cal = reference.with_image_size((640, 480))
    path = tmp_path / "calib.yaml"
    save_calibration(cal, path)
    back = load_calibration(path)
    assert back.image_size == (640, 480)
    for key in ("M1", "D1", "M2", "D2", "R", "T"):
        np.testing.assert_allclose(getattr(back, key), getattr(cal, key))
    assert back.rectification is not None
    text = path.read_text()
    for key in ("M1:", "D1:", "M2:", "D2:", "R:", "T:", "R1:", "P2:", "Q:", "image_width:"):
        assert key in text
