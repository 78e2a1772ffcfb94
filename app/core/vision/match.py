"""The right eye's part of a measurement: where in the right image a bobbin seen in the left can appear,
and which right-image outline is the same bobbin.

Both are decided in rectified coordinates, where the same scene point lies on the same row of both eyes
(issue 10: a few tenths of a degree between a real rig's eyes and principal points several pixels apart
put the same bobbin 10-15 px higher or lower in the raw right image), and the disparity is bounded by the
search range: d = f b / Z for Z in ``search_range_mm``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from app.core.vision.camera import Eye, StereoCalibration
from app.core.vision.localise import Candidate, Region, Roi

FloatArray = NDArray[np.float64]


def disparity_range_px(calib: StereoCalibration, search_range_mm: tuple[float, float]) -> tuple[float, float]:
    """(smallest, largest) rectified disparity of a point in the search range: d = f b / Z, so the far end
    gives the smallest."""
    f, b = calib.rect.focal_px, calib.rect.baseline_mm
    return f * b / search_range_mm[1], f * b / search_range_mm[0]


def rect_rows(region: Region, eye: Eye) -> tuple[float, float, float]:
    """(top, bottom, centre x) of a region of ``eye``'s raw image in that eye's rectified coordinates."""
    x, y, w, h = region.bbox
    xs = np.array([x + w / 2, x + w / 2, x + w / 2], float)
    ys = np.array([y, y + h, y + h / 2], float)
    rx, ry = eye.rectify(xs, ys)
    return float(ry[0]), float(ry[1]), float(rx[2])


def match_right(cand: Candidate, right_cands: list[Candidate], calib: StereoCalibration,
                search_range_mm: tuple[float, float]) -> list[Candidate]:
    """Right-image candidates that may be the same bobbin, best first: the same rectified rows, a
    disparity in the search range, about the same pixel width (the two eyes see a bobbin at nearly the
    same scale)."""
    left, right = calib.eyes()
    top, bottom, cx = rect_rows(cand.package, left)
    d_min, d_max = disparity_range_px(calib, search_range_mm)
    ranked = []
    for other in right_cands:
        t2, b2, cx2 = rect_rows(other.package, right)
        overlap = (min(bottom, b2) - max(top, t2)) / max(bottom - top, b2 - t2)
        disparity = cx - cx2
        if overlap < 0.7 or not d_min <= disparity <= d_max:
            continue
        ratio = other.package.bbox[2] / cand.package.bbox[2]
        if not 0.75 < ratio < 1.33:
            continue
        cost = (1.0 - overlap) + abs(np.log(ratio)) + 0.2 * (1.0 - other.score)
        ranked.append((cost, other))
    ranked.sort(key=lambda item: item[0])
    return [other for _, other in ranked]


EPIPOLAR_SLACK_PX = 40  # raw rows of the two eyes differ by the rectifying rotations and the distortion


def epipolar_band(roi: Roi, calib: StereoCalibration, search_range_mm: tuple[float, float]) -> Roi:
    """The part of the right image where a bobbin seen inside ``roi`` of the left image can appear."""
    assert calib.image_size is not None
    w, h = calib.image_size
    _, d_max = disparity_range_px(calib, search_range_mm)
    x0 = max(int(roi.x - d_max) - EPIPOLAR_SLACK_PX, 0)
    x1 = min(roi.x + roi.w + EPIPOLAR_SLACK_PX, w)
    y0 = max(roi.y - EPIPOLAR_SLACK_PX, 0)
    y1 = min(roi.y + roi.h + EPIPOLAR_SLACK_PX, h)
    return Roi(x0, y0, x1 - x0, y1 - y0)


BAND_SLACK_PX = 16  # raw pixels around the rectified band: the coarse outline is good to a few pixels


def rectified_band(bbox: tuple[int, int, int, int], calib: StereoCalibration, search_range_mm: tuple[float, float]
                   ) -> tuple[Roi, tuple[int, int]]:
    """The part of the raw right image where a bobbin seen in ``bbox`` of the raw left image can appear,
    and the raw right rows (first, last) that its outline spans there.

    Issue 10: a few tenths of a degree between the eyes and principal points several pixels apart put the
    same bobbin 10-15 px higher or lower in the raw right image, so the band is built in rectified
    coordinates: the same rectified rows, shifted left by a disparity that the search range allows, then
    mapped back through the right eye's rectification and distortion.
    """
    assert calib.image_size is not None
    w, h = calib.image_size
    left_eye, right_eye = calib.eyes()
    x, y, bw, bh = bbox
    cx = np.array([x, x + bw, x, x + bw, x, x + bw], float)
    cy = np.array([y, y, y + bh, y + bh, y + bh / 2, y + bh / 2], float)
    rx, ry = left_eye.rectify(cx, cy)
    d_min, d_max = disparity_range_px(calib, search_range_mm)
    top, bottom = float(ry.min()), float(ry.max())
    left, right = float(rx.min()) - d_max, float(rx.max()) - d_min
    gx = np.array([left, right, left, right, left, right])
    gy = np.array([top, top, bottom, bottom, 0.5 * (top + bottom), 0.5 * (top + bottom)])
    ux, uy = right_eye.unrectify(gx, gy)
    x0 = int(np.clip(np.floor(ux.min()) - BAND_SLACK_PX, 0, w - 1))
    x1 = int(np.clip(np.ceil(ux.max()) + BAND_SLACK_PX, x0 + 1, w))
    y0 = int(np.clip(np.floor(uy.min()) - BAND_SLACK_PX, 0, h - 1))
    y1 = int(np.clip(np.ceil(uy.max()) + BAND_SLACK_PX, y0 + 1, h))
    top_row, bottom_row = (int(np.clip(round(float(uy[k].mean())), 0, h - 1)) for k in ([0, 1], [2, 3]))
    span = (top_row, bottom_row)
    return Roi(x0, y0, x1 - x0, y1 - y0), span
