"""The work of one ad-hoc measurement, run in a worker process (so the event loop never waits on it).

Takes and returns plain data only (bytes, lists, dicts), so that it pickles across the process pool.
"""

from __future__ import annotations

import tempfile
from functools import lru_cache
from pathlib import Path
from typing import Any

from app.core.vision import draw
from app.core.vision.camera import StereoCalibration, load_calibration, split_side_by_side
from app.core.vision.errors import CalibrationError, VisionError
from app.core.vision.imageio import decode_image
from app.core.vision.localise import Roi
from app.core.vision.measure import MeasureOptions, measure_stereo
from app.core.vision.trace import Trace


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
        calibration_name: str = "the uploaded calibration", picture_max_bytes: int | None = None
        ) -> dict[str, Any]:
    """Returns ``{"result": <measure JSON>}`` or ``{"error": message, "kind": ...}``.

    With ``picture_max_bytes`` (``overlay=true``), either also carries ``"picture"``: what the measurement
    saw, drawn as ``measure --debug`` draws it (``app.core.vision.draw``), one JPEG for the frame, as
    ``{"jpeg": bytes, "width": int, "height": int}``. A failure has its picture too: that is when it matters."""
    traces: list[Trace] | None = [] if picture_max_bytes is not None else None
    eyes: tuple[Any, Any] | None = None
    outcome: dict[str, Any]
    try:
        if calibration_bytes is not None:
            calib = _uploaded(calibration_bytes, calibration_name)
        elif calibration_path is not None:
            calib = _configured(calibration_path, Path(calibration_path).stat().st_mtime)
        else:
            return {"error": "no camera calibration: configure YARN_CALIBRATION or upload one as 'calibration'",
                    "kind": "no-calibration", "field": "calibration"}
        if "frame" in images:
            eyes = split_side_by_side(decode_image(images["frame"], "frame", max_pixels))
        else:
            eyes = (decode_image(images["left"], "left", max_pixels),
                    decode_image(images["right"], "right", max_pixels))
        options = MeasureOptions(method=method, core_radius_mm=core_radius_mm)
        result = measure_stereo(eyes[0], eyes[1], calib, rois=[Roi(*r) for r in rois] or None, options=options,
                                traces=traces)
        outcome = {"result": result.to_dict()}
    except CalibrationError as exc:
        return {"error": str(exc), "kind": type(exc).__name__, "field": "calibration"}
    except VisionError as exc:
        outcome = {"error": str(exc), "kind": type(exc).__name__}
    if traces is not None and eyes is not None and picture_max_bytes is not None:
        try:
            jpeg, width, height = draw.encode_jpeg(draw.render(Trace.merged(traces), eyes[0], eyes[1]),
                                                   picture_max_bytes)
        except ValueError as exc:  # cannot happen above the setting's 20 kB floor; never lose the reading for it
            outcome["picture_problem"] = str(exc)
        else:
            outcome["picture"] = {"jpeg": jpeg, "width": width, "height": height}
    return outcome
