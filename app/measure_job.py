"""The work of one ad-hoc measurement, run in a worker process (so the event loop never waits on it).

Takes and returns plain data only (bytes, lists, dicts), so that it pickles across the process pool.
"""

from __future__ import annotations

import tempfile
from functools import lru_cache
from pathlib import Path
from typing import Any

from app.vision.camera import StereoCalibration, load_calibration, split_side_by_side
from app.vision.errors import CalibrationError, VisionError
from app.vision.imageio import decode_image
from app.vision.localise import Roi
from app.vision.measure import MeasureOptions, measure_stereo


@lru_cache(maxsize=4)
def _configured(path: str, mtime: float) -> StereoCalibration:
    calib = load_calibration(path)
    return calib.rectified() if calib.image_size is not None else calib


def _uploaded(data: bytes, name: str) -> StereoCalibration:
    """An uploaded calibration, read through a temporary file (OpenCV reads files); its errors name the
    upload, never the server's temporary path."""
    with tempfile.NamedTemporaryFile(suffix=".yaml") as fh:
        fh.write(data)
        fh.flush()
        try:
            return load_calibration(fh.name)
        except CalibrationError as exc:
            raise CalibrationError(str(exc).replace(fh.name, name).replace(Path(fh.name).name, name)) from None


def run(images: dict[str, bytes], calibration_path: str | None, calibration_bytes: bytes | None,
        rois: list[list[int]], method: str, core_radius_mm: float | None, max_pixels: int,
        calibration_name: str = "the uploaded calibration") -> dict[str, Any]:
    """Returns ``{"result": <measure JSON>}`` or ``{"error": message, "kind": ...}``."""
    try:
        if calibration_bytes is not None:
            calib = _uploaded(calibration_bytes, calibration_name)
        elif calibration_path is not None:
            calib = _configured(calibration_path, Path(calibration_path).stat().st_mtime)
        else:
            return {"error": "no camera calibration: configure YARN_CALIBRATION or upload one as 'calibration'",
                    "kind": "no-calibration", "field": "calibration"}
        if "frame" in images:
            left, right = split_side_by_side(decode_image(images["frame"], "frame", max_pixels))
        else:
            left = decode_image(images["left"], "left", max_pixels)
            right = decode_image(images["right"], "right", max_pixels)
        options = MeasureOptions(method=method, core_radius_mm=core_radius_mm)
        result = measure_stereo(left, right, calib, rois=[Roi(*r) for r in rois] or None, options=options)
        return {"result": result.to_dict()}
    except CalibrationError as exc:
        return {"error": str(exc), "kind": type(exc).__name__, "field": "calibration"}
    except VisionError as exc:
        return {"error": str(exc), "kind": type(exc).__name__}
