"""Ad-hoc measurement of an uploaded stereo pair; with a spindle id the result is stored as ``adhoc``."""

from __future__ import annotations

import asyncio
import base64
import logging
import uuid
from datetime import UTC, datetime
from typing import Annotated, Any

from fastapi import APIRouter, File, Form, Request, UploadFile
from starlette.concurrency import run_in_threadpool

from app import measure_job
from app.api.deps import LayoutDep, SettingsDep, Writer, require_spindle, write_session
from app.api.errors import Problem, problem_responses
from app.api.views import picture_url
from app.contract import MeasurementCreate, reading_fields
from app.core.vision.errors import InputError
from app.core.vision.imageio import image_dimensions, sniff_format
from app.core.vision.localise import Roi
from app.core.vision.measure import METHODS
from app.core.vocabulary import Method, Source
from app.store import Picture, store_with_picture

log = logging.getLogger("yarn_margin.api")
router = APIRouter(tags=["measure"], responses=problem_responses(400, 401, 403, 404, 413, 415, 422, 503))

RETRY_AFTER_S = "5"
MAX_ROIS = 16  # a frame holds one creel column or two: 1-4 bobbins each; more is a mistake or an abuse


async def _read_limited(upload: UploadFile, name: str, limit: int) -> bytes:
    data = await upload.read(limit + 1)
    if len(data) > limit:
        raise Problem(413, "Payload too large", f"{name} is larger than {limit} bytes (YARN_MAX_UPLOAD_BYTES)",
                      field=name, kind="too-large")
    return data


def _check_image(data: bytes, name: str, max_pixels: int) -> tuple[int, int]:
    if sniff_format(data) is None:
        raise Problem(415, "Unsupported media type", f"{name} is not a JPEG or PNG image (checked by content)",
                      field=name, kind="not-an-image")
    try:
        w, h = image_dimensions(data)
    except InputError as exc:
        raise Problem(422, "Invalid image", f"{name}: {exc}", field=name, kind="invalid-image") from None
    if w * h > max_pixels:
        raise Problem(413, "Payload too large", f"{name} declares {w}x{h} pixels, above the limit of {max_pixels} "
                      "(YARN_MAX_UPLOAD_PIXELS)", field=name, kind="too-many-pixels")
    return w, h


@router.post("/measure")
async def measure(
    request: Request, settings: SettingsDep, layout: LayoutDep, _caller: Writer,
    frame: Annotated[UploadFile | None, File(description="one side-by-side frame")] = None,
    left: Annotated[UploadFile | None, File()] = None,
    right: Annotated[UploadFile | None, File()] = None,
    calibration: Annotated[UploadFile | None, File(description="calibration YAML to use instead")] = None,
    roi: Annotated[list[str] | None, Form(description="X,Y,W,H in the raw left image, per spindle")] = None,
    spindle_id: Annotated[str | None, Form()] = None,
    method: Annotated[str, Form()] = Method.GEOMETRIC,
    core_radius_mm: Annotated[float | None, Form(gt=0)] = None,
    overlay: Annotated[bool, Form(description="also return the annotated picture of what was measured")] = False,
) -> dict[str, Any]:
    """Measure an uploaded pair. The work runs in a process pool; beyond YARN_MEASURE_QUEUE requests in
    flight the answer is 503 with Retry-After, so that ad-hoc measurements never stall the MES polls.

    With ``overlay=true`` the answer (and a failed measurement's 422) also carries ``picture``: both eyes
    with what each stage saw drawn on them, as ``measure --debug`` draws it, a JPEG in base64. Stored under
    a spindle, the picture is kept with the reading (``picture.url``; YARN_PICTURES_KEPT)."""
    if method not in METHODS:
        raise Problem(422, "Invalid request", f"method must be one of {', '.join(METHODS)}", field="method",
                      kind="invalid-request")
    if spindle_id is not None:
        require_spindle(layout, spindle_id)
    if frame is not None and (left is not None or right is not None):
        raise Problem(422, "Invalid request", "send either frame or left + right, not both", field="frame",
                      kind="invalid-request")
    if frame is None and (left is None or right is None):
        raise Problem(422, "Invalid request", "send frame, or both left and right", field="left" if left is None
                      else "right", kind="invalid-request")
    rois: list[list[int]] = []
    if len(roi or []) > MAX_ROIS:
        raise Problem(422, "Invalid request", f"at most {MAX_ROIS} roi per request (one per spindle in view); got "
                      f"{len(roi or [])}", field="roi", kind="invalid-request")
    for text in roi or []:
        try:
            rois.append(Roi.parse(text).as_list())
        except InputError as exc:
            raise Problem(422, "Invalid request", str(exc), field="roi", kind="invalid-request") from None
    limit = settings.max_upload_bytes
    images: dict[str, bytes] = {}
    sizes = {}
    for name, upload in (("frame", frame), ("left", left), ("right", right)):
        if upload is not None:
            images[name] = await _read_limited(upload, name, limit)
            sizes[name] = _check_image(images[name], name, settings.max_upload_pixels)
    if "left" in sizes and sizes["left"] != sizes["right"]:
        (lw, lh), (rw, rh) = sizes["left"], sizes["right"]
        raise Problem(422, "Invalid request", f"left is {lw}x{lh} but right is {rw}x{rh}", field="right",
                      kind="size-mismatch")
    calib_bytes = await _read_limited(calibration, "calibration", limit) if calibration is not None else None

    state = request.app.state
    if state.measure_in_flight >= settings.measure_queue:
        state.metrics.measure_failures.labels("busy").inc()
        raise Problem(503, "Service unavailable", "too many measurements in progress; retry shortly",
                      headers={"Retry-After": RETRY_AFTER_S}, kind="busy")
    state.measure_in_flight += 1
    try:
        loop = asyncio.get_running_loop()
        outcome = await loop.run_in_executor(
            state.measure_pool, measure_job.run, images,
            str(settings.calibration) if settings.calibration else None, calib_bytes, rois, method, core_radius_mm,
            settings.max_upload_pixels, f"calibration upload {calibration.filename!r}" if calibration is not None
            else "the uploaded calibration", settings.picture_max_bytes if overlay else None)
    finally:
        state.measure_in_flight -= 1
    if "picture_problem" in outcome:
        log.warning("POST /measure: no picture: %s", outcome["picture_problem"])
    picture = _picture(outcome.get("picture"))
    shown = None if picture is None else {"picture": _public(picture)}  # encoded once, for any answer
    if "error" in outcome:
        state.metrics.measure_failures.labels(outcome.get("kind", "error")).inc()
        raise Problem(422, "Measurement failed", outcome["error"], field=outcome.get("field"),
                      kind="measurement-failed", extra=shown)
    result: dict[str, Any] = outcome["result"]
    if shown is not None:
        result.update(shown)
    result["stored_ids"] = []
    if spindle_id is not None:
        if len(result["bobbins"]) != 1:
            raise Problem(422, "Measurement failed", f"{len(result['bobbins'])} bobbins found; to store a "
                          "measurement for one spindle, give the ROI of that spindle", field="roi",
                          kind="ambiguous", extra=shown)
        b = result["bobbins"][0]
        item = MeasurementCreate(client_id=f"adhoc-{uuid.uuid4()}", spindle_id=spindle_id,
                                 measured_at=datetime.now(UTC), source=Source.ADHOC, method=result["method"],
                                 **reading_fields(b))
        async with write_session(request) as session:  # not for the whole request: measuring takes seconds
            stored = await run_in_threadpool(store_with_picture, session, item, layout, picture,
                                             settings.pictures_kept)
        state.metrics.measurements_stored.inc(1)
        result["stored_ids"] = [stored.id]
        if picture is not None and settings.pictures_kept > 0:
            result["picture"]["url"] = picture_url(stored.id)
    return result


def _picture(drawn: dict[str, Any] | None) -> Picture | None:
    return None if drawn is None else Picture("image/jpeg", drawn["width"], drawn["height"], drawn["jpeg"])


def _public(picture: Picture) -> dict[str, Any]:
    return {"media_type": picture.media_type, "width": picture.width, "height": picture.height,
            "data_base64": base64.b64encode(picture.data).decode("ascii"), "url": None}
