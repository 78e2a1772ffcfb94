"""Batches of measurements from the capture worker, idempotent by client id; the picture of an ad-hoc reading."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated

from fastapi import APIRouter, Path, Request, Response

from app.api.deps import LayoutDep, Reader, SessionDep, SettingsDep, Writer, refuse_clock_ahead
from app.api.errors import Problem, problem_responses
from app.contract import MeasurementBatch
from app.schemas import BatchResult
from app.store import UnknownSpindleError, picture_of, store_measurements

router = APIRouter(tags=["measurements"], responses=problem_responses(400, 401, 403, 404, 413, 422, 503))

PICTURE_CACHE = "private, max-age=86400, immutable"  # a stored picture never changes; it may be deleted
# A measurement id as the database holds it (a 32-bit integer on PostgreSQL): a larger one is a 422, not a
# driver error.
MeasurementId = Annotated[int, Path(ge=1, le=2**31 - 1)]


@router.post("/measurements", response_model=BatchResult, status_code=201)
def post_measurements(batch: MeasurementBatch, request: Request, response: Response, layout: LayoutDep,
                      session: SessionDep, settings: SettingsDep, _caller: Writer) -> BatchResult:
    """Store a batch in one transaction. Every item's client_id makes retries safe: items stored before
    come back with ``created: false`` and are not stored again. A batch naming an unknown spindle (404) or
    holding a reading stamped more than YARN_MAX_CLOCK_AHEAD_S ahead of the server clock (422) stores
    nothing."""
    now = datetime.now(UTC)
    refuse_clock_ahead(settings, now, [(f"measurements.{i}.measured_at", m.measured_at)
                                       for i, m in enumerate(batch.measurements)])
    unknown = [m.spindle_id for m in batch.measurements if m.spindle_id not in layout.spindles]
    if unknown:
        raise Problem(404, "Not found", f"unknown spindle(s): {', '.join(sorted(set(unknown)))}",
                      field="measurements.spindle_id", kind="unknown-spindle")
    try:
        items = store_measurements(session, batch.measurements, layout)
    except UnknownSpindleError as exc:
        raise Problem(404, "Not found", str(exc), field="measurements.spindle_id", kind="unknown-spindle") from None
    created = sum(i.created for i in items)
    request.app.state.metrics.measurements_stored.inc(created)
    if created == 0:
        response.status_code = 200
    return BatchResult(stored=created, duplicates=len(items) - created, items=items)


@router.get("/measurements/{measurement_id}/picture", response_class=Response,
            responses={200: {"content": {"image/jpeg": {}}, "description": "the annotated picture"}})
def picture(measurement_id: MeasurementId, session: SessionDep, _caller: Reader) -> Response:
    """The annotated picture of an ad-hoc measurement stored with ``overlay=true`` (``POST /measure``):
    both eyes with what each stage saw. 404 when the reading has none, or its picture was among the
    oldest beyond YARN_PICTURES_KEPT."""
    found = picture_of(session, measurement_id)
    if found is None:
        raise Problem(404, "Not found", f"measurement {measurement_id} has no stored picture (only ad-hoc readings "
                      "measured with overlay=true have one, and only the newest YARN_PICTURES_KEPT are kept)",
                      field="measurement_id", kind="no-picture")
    return Response(found.data, media_type=found.media_type, headers={"Cache-Control": PICTURE_CACHE})
