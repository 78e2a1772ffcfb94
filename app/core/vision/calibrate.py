"""Zhang's chessboard calibration of a stereo pair, kept apart from file and console I/O.

The algorithm (after ROS ``camera_calibration``): sub-pixel chessboard corners in each view, a per-eye
``cv2.calibrateCamera``, then ``cv2.stereoCalibrate`` with the intrinsics fixed. Views whose stereo
reprojection error stands out are dropped and the calibration is run again, once.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from app.core.vision.camera import StereoCalibration
from app.core.vision.errors import CalibrationError

MIN_VIEWS = 5
# A view is an outlier when its RMS is this many times the median view RMS and above the floor below.
OUTLIER_FACTOR = 3.0
OUTLIER_FLOOR_PX = 0.5

Corners = NDArray[np.float32]  # (N, 1, 2) pixel positions of the inner corners


@dataclass(frozen=True)
class ViewReport:
    name: str
    rms_px: float | None  # stereo reprojection RMS of this view; None when the board was not found
    used: bool
    reason: str  # "" when used; otherwise why not


@dataclass(frozen=True)
class CalibrationResult:
    calibration: StereoCalibration
    rms_px: float  # overall stereo RMS reprojection error of the views used
    left_rms_px: float
    right_rms_px: float
    views: list[ViewReport]


def board_points(board: tuple[int, int], square_mm: float) -> NDArray[np.float32]:
    """(cols*rows, 3) corner positions on the board plane z = 0, in millimetres."""
    cols, rows = board
    grid = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2).astype(np.float32)
    return np.hstack([grid * square_mm, np.zeros((cols * rows, 1), np.float32)])


def find_corners(gray: NDArray[np.uint8], board: tuple[int, int]) -> Corners | None:
    """Sub-pixel inner corners of a chessboard with ``board = (cols, rows)`` inner corners, or None.

    Large frames are searched at reduced size first (the coarse search is the slow part), then refined
    at full resolution with ``cornerSubPix``.
    """
    if gray.ndim != 2:
        gray = cv2.cvtColor(gray, cv2.COLOR_BGR2GRAY)
    scale = 1.0
    search = gray
    if max(gray.shape) > 1000:
        scale = 1000.0 / max(gray.shape)
        search = cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(search, board, flags=flags)
    if not found or corners is None:
        return None
    corners = (corners / scale).astype(np.float32)
    # Window about a third of a square, so neighbouring corners never fall inside it.
    spacing = float(np.median(np.linalg.norm(np.diff(corners.reshape(-1, 2), axis=0), axis=1)))
    win = int(np.clip(spacing / 3.0, 3, 11))
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
    cv2.cornerSubPix(gray, corners, (win, win), (-1, -1), criteria)
    return corners


def _view_rms(obj: NDArray[np.float32], img: Corners, rvec: NDArray[np.float64], tvec: NDArray[np.float64],
              M: NDArray[np.float64], D: NDArray[np.float64]) -> float:
    proj, _ = cv2.projectPoints(obj, rvec, tvec, M, D)
    return float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img.reshape(-1, 2)) ** 2, axis=1))))


def _calibrate_once(
    obj: NDArray[np.float32], left: list[Corners], right: list[Corners], image_size: tuple[int, int], flags: int
) -> tuple[StereoCalibration, float, float, float, list[float]]:
    objs = [obj] * len(left)
    rms_l, M1, D1, rv_l, tv_l = cv2.calibrateCamera(objs, left, image_size, None, None, flags=flags)
    rms_r, M2, D2, _, _ = cv2.calibrateCamera(objs, right, image_size, None, None, flags=flags)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-6)
    rms, M1, D1, M2, D2, R, T, _, _ = cv2.stereoCalibrate(
        objs, left, right, M1, D1, M2, D2, image_size, flags=cv2.CALIB_FIX_INTRINSIC, criteria=criteria
    )
    per_view: list[float] = []
    for i in range(len(left)):
        e_l = _view_rms(obj, left[i], rv_l[i], tv_l[i], M1, D1)
        # The right eye's pose of the same board follows from the stereo extrinsics: X_r = R X_l + T.
        R_l, _ = cv2.Rodrigues(rv_l[i])
        rv_r, _ = cv2.Rodrigues(R @ R_l)
        tv_r = R @ tv_l[i].reshape(3, 1) + T.reshape(3, 1)
        e_r = _view_rms(obj, right[i], rv_r, tv_r, M2, D2)
        per_view.append(float(np.sqrt((e_l**2 + e_r**2) / 2.0)))
    calib = StereoCalibration(
        M1=M1, D1=D1.ravel(), M2=M2, D2=D2.ravel(), R=R, T=T.ravel(), image_size=image_size, rms_px=float(rms)
    )
    return calib, float(rms), float(rms_l), float(rms_r), per_view


def calibrate_stereo(
    views: Sequence[tuple[str, NDArray[np.uint8], NDArray[np.uint8]]],
    board: tuple[int, int],
    square_mm: float,
    flags: int = 0,
    progress: Callable[[str], None] | None = None,
) -> CalibrationResult:
    """Calibrate a stereo camera from named (left, right) chessboard image pairs.

    ``board`` counts inner corners (cols, rows); ``square_mm`` sets the unit of ``T``.
    ``progress`` receives one line per view as it is processed.
    """
    if square_mm <= 0:
        raise CalibrationError(f"--square-mm must be positive; got {square_mm}")
    say = progress or (lambda _line: None)
    image_size: tuple[int, int] | None = None
    names: list[str] = []
    left_pts: list[Corners] = []
    right_pts: list[Corners] = []
    reports: dict[str, ViewReport] = {}
    for n, (name, left, right) in enumerate(views, start=1):
        size = (left.shape[1], left.shape[0])
        if (right.shape[1], right.shape[0]) != size:
            reports[name] = ViewReport(name, None, False, "left and right sizes differ")
            say(f"view {n}/{len(views)} {name}: skipped, left and right sizes differ")
            continue
        if image_size is None:
            image_size = size
        elif size != image_size:
            reports[name] = ViewReport(name, None, False, f"size {size} differs from {image_size}")
            say(f"view {n}/{len(views)} {name}: skipped, size differs from the first view")
            continue
        c_l, c_r = find_corners(left, board), find_corners(right, board)
        if c_l is None or c_r is None:
            eye = "left" if c_l is None else "right"
            reports[name] = ViewReport(name, None, False, f"board not found in the {eye} image")
            say(f"view {n}/{len(views)} {name}: board not found in the {eye} image")
            continue
        names.append(name)
        left_pts.append(c_l)
        right_pts.append(c_r)
        say(f"view {n}/{len(views)} {name}: board found")
    if image_size is None or len(names) < MIN_VIEWS:
        raise CalibrationError(
            f"only {len(names)} usable chessboard pairs with {board[0]}x{board[1]} inner corners; "
            f"need at least {MIN_VIEWS}"
        )
    obj = board_points(board, square_mm)
    calib, rms, rms_l, rms_r, per_view = _calibrate_once(obj, left_pts, right_pts, image_size, flags)
    median = float(np.median(per_view))
    limit = max(OUTLIER_FACTOR * median, OUTLIER_FLOOR_PX)
    keep = [i for i, e in enumerate(per_view) if e <= limit]
    dropped = {names[i]: per_view[i] for i in range(len(names)) if i not in keep}
    if dropped and len(keep) >= MIN_VIEWS:
        for name, err in dropped.items():
            say(f"dropping {name}: RMS {err:.3f} px is above {limit:.3f} px ({OUTLIER_FACTOR:g}x the median)")
        names_kept = [names[i] for i in keep]
        calib, rms, rms_l, rms_r, per_view_kept = _calibrate_once(
            obj, [left_pts[i] for i in keep], [right_pts[i] for i in keep], image_size, flags
        )
        for name, err in zip(names_kept, per_view_kept, strict=True):
            reports[name] = ViewReport(name, err, True, "")
        for name, err in dropped.items():
            reports[name] = ViewReport(name, err, False, f"outlier: RMS above {limit:.3f} px")
    else:
        for name, err in zip(names, per_view, strict=True):
            reports[name] = ViewReport(name, err, True, "")
    ordered = [reports[name] for name, _, _ in views if name in reports]
    return CalibrationResult(calib, rms, rms_l, rms_r, ordered)
