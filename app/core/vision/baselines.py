"""The two comparison methods of the paper's Table 1 (Sec. 4.3.3).

- ``monocular``: the package's pixel width times a millimetre-per-pixel scale fixed at a reference
  distance (Z_ref / f). It needs the true distance to be the reference one, and it measures the chord
  between the two tangent rays, not the diameter (the paper's Fig. 3), so it underestimates.
- ``sgbm``: dense disparity from ``cv2.StereoSGBM`` on whole rectified images; the radius is the core
  radius plus the depth difference between the core's front surface and the package's front surface.
  Repetitive yarn texture and self-occlusion make the matching unreliable, which is the paper's point.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from app.core.vision.camera import StereoCalibration
from app.core.vision.edges import Silhouette
from app.core.vision.errors import MethodError

FloatArray = NDArray[np.float64]


def monocular_radius_mm(left: Silhouette, focal_px: float, reference_distance_mm: float,
                        working_range_mm: tuple[float, float]) -> tuple[float, float]:
    """Half the rectified pixel width at mid-height, scaled at the reference distance; and its one-sigma
    uncertainty (mm).

    The method's error is its scale: a bobbin at distance Z reads Z_ref / Z times its size. Not knowing Z
    (that is the method) but knowing the bobbin is somewhere in the working range, taken as uniform over
    it, gives sigma = R * (Z_max - Z_min) / (sqrt(12) Z_ref): 6 % of the radius for 540-671 mm at 600 mm.
    The chord-for-diameter bias (a further -1 to -3 %) is left in the reading, as the paper does."""
    y = 0.5 * (left.left.y_ref + left.right.y_ref)
    width_px = left.right.x_at(y) - left.left.x_at(y)
    radius = 0.5 * width_px * reference_distance_mm / focal_px
    lo, hi = working_range_mm
    return float(radius), float(radius * (hi - lo) / (np.sqrt(12.0) * reference_distance_mm))


# SGBM's disparity error on wound yarn, one sigma, in pixels: chosen from Table 1 (bench/table1.py, stop 18:
# MAE 16.7 mm over the 27 bobbins in 540-671 mm, i.e. about 4 px of disparity at 600 mm, where one pixel is
# Z^2 / (f B) = 4 mm). The patches' own spread is far smaller: the errors are systematic (a wrong match
# repeats along the texture), so the spread alone claimed 5-6 mm for errors of 14.
SGBM_DISPARITY_ERROR_PX = 4.0


@dataclass(frozen=True)
class SgbmDepth:
    """Depth (mm) of every rectified left pixel from SGBM disparity; NaN where matching failed."""

    depth_mm: NDArray[np.float32]

    @classmethod
    def compute(cls, left: NDArray[np.uint8], right: NDArray[np.uint8], calib: StereoCalibration,
                max_disparity: int = 256) -> SgbmDepth:
        rect = calib.rect
        size = (left.shape[1], left.shape[0])
        gl = cv2.cvtColor(left, cv2.COLOR_BGR2GRAY) if left.ndim == 3 else left
        gr = cv2.cvtColor(right, cv2.COLOR_BGR2GRAY) if right.ndim == 3 else right
        m1 = cv2.initUndistortRectifyMap(calib.M1, calib.D1, rect.R1, rect.P1, size, cv2.CV_16SC2)
        m2 = cv2.initUndistortRectifyMap(calib.M2, calib.D2, rect.R2, rect.P2, size, cv2.CV_16SC2)
        rl = cv2.remap(gl, m1[0], m1[1], cv2.INTER_LINEAR)
        rr = cv2.remap(gr, m2[0], m2[1], cv2.INTER_LINEAR)
        block = 5
        sgbm = cv2.StereoSGBM_create(  # type: ignore[attr-defined]
            minDisparity=0, numDisparities=max_disparity, blockSize=block,
            P1=8 * block * block, P2=32 * block * block, disp12MaxDiff=1, uniquenessRatio=10,
            speckleWindowSize=100, speckleRange=2, mode=cv2.STEREO_SGBM_MODE_SGBM,
        )
        disp = sgbm.compute(rl, rr).astype(np.float32) / 16.0
        with np.errstate(divide="ignore", invalid="ignore"):
            depth = np.where(disp > 0, rect.focal_px * rect.baseline_mm / disp, np.nan).astype(np.float32)
        return cls(depth)

    def _front_depth(self, sil: Silhouette, exclude_rows: tuple[float, float] | None = None
                     ) -> tuple[float, float]:
        """Median depth over the central fifth of an object's width on the middle of its rows, in the
        rectified left image (where the silhouette lines live); rows inside ``exclude_rows`` are skipped
        (a core's silhouette runs from one stub to the other, behind the package)."""
        h, w = self.depth_mm.shape
        y0, y1 = sil.left.y_span
        rows = np.arange(int(max(y0, 0)), int(min(y1, h - 1)) + 1)
        if exclude_rows is None:
            rows = rows[(rows >= y0 + 0.2 * (y1 - y0)) & (rows <= y0 + 0.8 * (y1 - y0))]
        else:
            rows = rows[(rows < exclude_rows[0]) | (rows > exclude_rows[1])]
        values = []
        for r in rows:
            xl, xr = sil.left.x_at(float(r)), sil.right.x_at(float(r))
            c0, c1 = int(max(xl + 0.4 * (xr - xl), 0)), int(min(xl + 0.6 * (xr - xl), w - 1))
            values.append(self.depth_mm[r, c0:c1 + 1])
        patch = np.concatenate(values) if values else np.zeros(0, np.float32)
        valid = patch[np.isfinite(patch)]
        if valid.size < 10:
            raise MethodError("SGBM found no valid disparity on the bobbin")
        median = float(np.median(valid))
        return median, 1.4826 * float(np.median(np.abs(valid - median)))

    def radius_mm(self, package: Silhouette, core: Silhouette | None, core_radius_mm: float | None,
                  focal_px: float, baseline_mm: float) -> tuple[float, float]:
        """Core radius plus the depth of the core's front minus the package's front; and its one-sigma
        uncertainty (mm).

        The uncertainty is the spread of the two depth patches (robust: 1.4826 MAD), in quadrature, not
        divided by the square root of their pixel counts: on repetitive yarn SGBM's errors are correlated
        over whole patches (a wrong match repeats along the texture), so averaging pixels does not reduce
        them. Its floor is SGBM_DISPARITY_ERROR_PX of disparity at the package's depth on each patch,
        sqrt(2) e Z^2 / (f B): 23 mm at 600 mm for this camera."""
        if core is None:
            raise MethodError("the SGBM method needs the core tube in view")
        if core_radius_mm is None:
            raise MethodError("the SGBM method needs a core radius (measured or given)")
        # The package's straight sides end before its end faces do (the faces' ellipses and the trimmed
        # rows), so rows just beyond them may still be the package's face: of each core stub, only the
        # outer half (furthest from the package) is used.
        top = min(package.left.y_span[0], package.right.y_span[0])
        bottom = max(package.left.y_span[1], package.right.y_span[1])
        core_top, core_bottom = min(core.left.y_span[0], core.right.y_span[0]), max(core.left.y_span[1],
                                                                                    core.right.y_span[1])
        span = (0.5 * (core_top + top) if core_top < top else top, 0.5 * (bottom + core_bottom)
                if core_bottom > bottom else bottom)
        core_z, core_spread = self._front_depth(core, exclude_rows=span)
        package_z, package_spread = self._front_depth(package)
        floor = np.sqrt(2.0) * SGBM_DISPARITY_ERROR_PX * package_z ** 2 / (focal_px * baseline_mm)
        sigma = max(float(np.hypot(core_spread, package_spread)), float(floor))
        return core_radius_mm + (core_z - package_z), sigma
