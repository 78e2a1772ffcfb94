"""Spindles: the MES margin read, listings, history, and operators' bobbin changes."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Annotated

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
from app.api.etags import conditional, weak_etag
from app.api.views import picture_url
from app.contract import MeasurementPublic, as_utc
from app.core import forecast as fc
from app.core.views import margin_view
from app.core.vocabulary import Source, Status
from app.db.models import Measurement
from app.schemas import (
    ChangePublic,
    MarginPublic,
    Page,
    ReplacementCreate,
    ReplacementPublic,
)
from app.store import (
    UnknownSpindleError,
    changes,
    forecasts,
    readings_since,
    record_replacement,
    states,
    with_pictures,
)
from app.ui.chart import ChartChange, ChartForecast, ChartReading, spindle_chart

router = APIRouter(tags=["spindles"], responses=problem_responses(400, 401, 403, 404, 413, 422, 503))

CHART_READINGS = 2000  # a month of patrols every 20 min is ~2,200: the picture stays under ~1 MB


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
    tag = weak_etag(f"{spindle_id}|{state.measurement_id if state else 0}|{view.status}|{view.prediction_state}")
    return conditional(view.model_dump_json(), tag, if_none_match)


@router.get("/spindles", response_model=Page[MarginPublic])
def list_spindles(layout: LayoutDep, session: SessionDep, settings: SettingsDep, _caller: Reader,
                  machine: str | None = None, status: Status | None = None,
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
    pictured = with_pictures(session, [m.id for m in items if m.source == Source.ADHOC])
    for m in items:
        if m.id in pictured:
            m.picture_url = picture_url(m.id)
    return Page[MeasurementPublic](items=items, total=total, offset=offset, limit=limit)


@router.get("/spindles/{spindle_id}/chart.svg", response_class=Response,
            responses={200: {"content": {"image/svg+xml": {}}, "description": "the chart"}})
def chart(spindle_id: str, layout: LayoutDep, session: SessionDep, _caller: Reader,
          hours: Annotated[float, Query(gt=0, le=24 * 30, description="how far back the readings go")] = 48.0,
          ) -> Response:
    """The spindle's package radius against time as SVG (the spindle page, ``/ui/spindles/{id}``): the
    readings of the last ``hours`` with ±2 sigma bars, flagged ones marked, bobbin changes, and the forecast
    to run-out with its 95 % interval. At most the newest CHART_READINGS readings are drawn."""
    require_spindle(layout, spindle_id)
    sp = layout.spindles[spindle_id]
    now = datetime.now(UTC)
    rows = readings_since(session, spindle_id, now - timedelta(hours=hours), CHART_READINGS)
    # The axis starts at the first reading in the window (a young history is not a dot at the right edge).
    start = max(now - timedelta(hours=hours), as_utc(rows[0].measured_at) - timedelta(minutes=10)) if rows \
        else now - timedelta(hours=hours)
    pictured = with_pictures(session, [r.id for r in rows if r.source == Source.ADHOC])
    readings = [ChartReading(as_utc(r.measured_at), r.radius_mm, r.uncertainty_mm, tuple(r.flags or ()),
                             picture_url(r.id) if r.id in pictured else None) for r in rows]
    found = [ChartChange(c["changed_at"], str(c["source"])) for c in changes(session, spindle_id, CHART_READINGS)]  # type: ignore[arg-type]
    f = fc.forecast(forecasts(session, [spindle_id]).get(spindle_id) or fc.Filter(), sp.spec, now)
    line = None
    end = now + max((now - start) / 4, timedelta(minutes=10))
    if f.line_from is not None and f.empty_at is not None:
        earliest, latest = f.empty_interval or (None, None)
        line = ChartForecast(f.line_from[0], f.line_from[1], f.empty_at, earliest, latest)
        # Run-out in view when it is within the window's length ahead; a far one is cut at the edge.
        end = max(end, min(latest or f.empty_at, now + timedelta(hours=hours)))
    core = f.tube_mm if f.tube_mm is not None else sp.spec.core_radius_mm  # the forecast's s is to the tube
    svg = spindle_chart(readings, found, core, sp.spec.full_radius_mm, line, start, end,
                        f"{spindle_id}: package radius over the last {hours:g} h, with the forecast")
    return Response(svg, media_type="image/svg+xml", headers={"Cache-Control": "no-cache"})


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
