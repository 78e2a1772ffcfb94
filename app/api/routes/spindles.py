"""Spindles: the MES margin read, listings, history, and operators' bobbin changes."""

from __future__ import annotations

import hashlib
from datetime import UTC, datetime
from typing import Annotated, Literal

from fastapi import APIRouter, Body, Header, Query, Response
from sqlalchemy import func, select

from app.api.deps import (
    LayoutDep,
    LoopReaderDep,
    Reader,
    SessionDep,
    SettingsDep,
    Writer,
    query_time,
    refuse_clock_ahead,
    require_spindle,
)
from app.api.errors import Problem, problem_responses
from app.db.models import Measurement
from app.schemas import (
    ChangePublic,
    MarginPublic,
    MeasurementPublic,
    Page,
    ReplacementCreate,
    ReplacementPublic,
)
from app.store import UnknownSpindleError, changes, forecasts, margin_view, record_replacement, states

router = APIRouter(tags=["spindles"], responses=problem_responses(400, 401, 403, 404, 413, 422, 503))

StatusName = Literal["ok", "low", "critical", "empty", "stale", "unknown"]


def none_match(if_none_match: str, etag: str) -> bool:
    """RFC 9110 13.1.2: ``*`` matches any current representation, and the list's tags compare weakly
    (``W/"x"`` and ``"x"`` are the same tag), so a client that drops the ``W/`` still gets its 304."""
    if if_none_match.strip() == "*":
        return True
    opaque = etag.removeprefix("W/")
    return any(tag.strip().removeprefix("W/") == opaque for tag in if_none_match.split(","))


@router.get("/spindles/{spindle_id}/margin", response_model=MarginPublic)
async def margin(spindle_id: str, layout: LayoutDep, reader: LoopReaderDep,
                 settings: SettingsDep, _caller: Reader, if_none_match: Annotated[str | None, Header()] = None
                 ) -> Response:
    """The MES contract (docs/mes-api.md). A weak ETag names the measurement and status: while neither
    changes, a conditional poll gets 304 and no body.

    The polled read, kept lean (bench/api_load.py): one Core query by primary key (``store.margin_inputs``),
    run where it costs least and cannot stall the loop (``deps.LoopReader``); and the view serialised once,
    here, to the bytes of the answer (``response_model`` stays for the OpenAPI schema; FastAPI would otherwise
    validate and serialise it a second time)."""
    require_spindle(layout, spindle_id)
    state, model = await reader.margin_inputs(spindle_id)
    view = margin_view(layout, spindle_id, state, datetime.now(UTC), settings.stale_after_s, model)
    tag = hashlib.sha256(f"{spindle_id}|{state.measurement_id if state else 0}|{view.status}|"
                         f"{view.prediction_state}".encode()).hexdigest()
    headers = {"ETag": f'W/"{tag[:20]}"', "Cache-Control": "no-cache"}
    if if_none_match is not None and none_match(if_none_match, headers["ETag"]):
        return Response(status_code=304, headers=headers)
    return Response(view.model_dump_json(), media_type="application/json", headers=headers)


@router.get("/spindles", response_model=Page[MarginPublic])
def list_spindles(layout: LayoutDep, session: SessionDep, settings: SettingsDep, _caller: Reader,
                  machine: str | None = None, status: StatusName | None = None,
                  offset: Annotated[int, Query(ge=0)] = 0, limit: Annotated[int, Query(ge=1, le=1000)] = 100
                  ) -> Page[MarginPublic]:
    """Every spindle's margin view, in layout order, filtered by machine and status."""
    ids = [sid for sid, sp in layout.spindles.items() if machine is None or sp.machine_id == machine]
    now = datetime.now(UTC)
    found, models = states(session, ids), forecasts(session, ids)
    views = [margin_view(layout, sid, found.get(sid), now, settings.stale_after_s, models.get(sid)) for sid in ids]
    if status is not None:
        views = [v for v in views if v.status == status]
    return Page[MarginPublic](items=views[offset:offset + limit], total=len(views), offset=offset, limit=limit)


@router.get("/spindles/{spindle_id}/measurements", response_model=Page[MeasurementPublic])
def history(spindle_id: str, layout: LayoutDep, session: SessionDep, _caller: Reader,
            since: datetime | None = None, until: datetime | None = None,
            offset: Annotated[int, Query(ge=0)] = 0, limit: Annotated[int, Query(ge=1, le=1000)] = 100
            ) -> Page[MeasurementPublic]:
    """Stored measurements of one spindle, newest first, optionally within [since, until)."""
    require_spindle(layout, spindle_id)
    since, until = query_time("since", since), query_time("until", until)
    q = select(Measurement).where(Measurement.spindle_id == spindle_id)
    if since is not None:
        q = q.where(Measurement.measured_at >= since)
    if until is not None:
        q = q.where(Measurement.measured_at < until)
    total = session.scalar(select(func.count()).select_from(q.subquery())) or 0
    rows = session.scalars(q.order_by(Measurement.measured_at.desc(), Measurement.id.desc())
                           .offset(offset).limit(limit))
    items = [MeasurementPublic.model_validate(r, from_attributes=True) for r in rows]
    return Page[MeasurementPublic](items=items, total=total, offset=offset, limit=limit)


@router.get("/spindles/{spindle_id}/changes", response_model=list[ChangePublic])
def list_changes(spindle_id: str, layout: LayoutDep, session: SessionDep, _caller: Reader,
                 limit: Annotated[int, Query(ge=1, le=1000)] = 100) -> list[ChangePublic]:
    """Bobbin changes of a spindle, newest first: detected in the readings (when the new bobbin was first
    read, when it was decided, and the evidence: the level before, the first reading after, whether the next
    reading confirmed it) and posted by operators."""
    require_spindle(layout, spindle_id)
    return [ChangePublic.model_validate(c) for c in changes(session, spindle_id, limit)]


@router.post("/spindles/{spindle_id}/replacements", response_model=ReplacementPublic, status_code=201)
def replace(spindle_id: str, layout: LayoutDep, session: SessionDep, response: Response,
            settings: SettingsDep, _caller: Writer,
            body: Annotated[ReplacementCreate | None, Body(description="all optional; no body: replaced now")] = None,
            ) -> ReplacementPublic:
    """An operator records a bobbin change. Retries with the same client_id return the first record (200).
    A change stamped more than YARN_MAX_CLOCK_AHEAD_S in the future is a 422 (it would void the readings
    until then)."""
    require_spindle(layout, spindle_id)
    body = body or ReplacementCreate()
    now = datetime.now(UTC)
    refuse_clock_ahead(settings, now, [("replaced_at", body.replaced_at)])
    try:
        row, created = record_replacement(session, spindle_id, body.replaced_at or now, body.operator,
                                          body.note, body.client_id)
    except UnknownSpindleError as exc:
        raise Problem(404, "Not found", str(exc), field="spindle_id", kind="unknown-spindle") from None
    if not created:
        response.status_code = 200
    return ReplacementPublic(id=row.id, spindle_id=row.spindle_id, replaced_at=row.replaced_at,
                             operator=row.operator, note=row.note, created=created)
