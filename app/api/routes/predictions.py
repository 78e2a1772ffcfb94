"""Run-out predictions and the replacement schedule (docs/forecasting.md)."""

from __future__ import annotations

import re
from datetime import UTC, datetime, timedelta
from typing import Annotated

from fastapi import APIRouter, Query

from app.api.deps import LayoutDep, Reader, SessionDep, SettingsDep, query_time, require_spindle
from app.api.errors import Problem, problem_responses
from app.api.views import build_plan
from app.core.views import prediction_view
from app.schemas import PredictionPublic, SchedulePublic, VisitPublic
from app.store import forecasts

router = APIRouter(tags=["predictions"], responses=problem_responses(401, 404, 422, 503))

_DURATION = re.compile(r"^\s*(\d+(?:\.\d+)?)\s*(s|m|min|h|d)?\s*$")
_UNIT_S = {None: 3600.0, "s": 1.0, "m": 60.0, "min": 60.0, "h": 3600.0, "d": 86400.0}
MAX_HORIZON = timedelta(days=7)


def parse_duration(text: str, field: str) -> timedelta:
    m = _DURATION.match(text)
    if m is None:
        raise Problem(422, "Invalid request", f"{field} must be a duration such as 4h, 90m or 3600s", field=field,
                      kind="invalid-request")
    seconds = float(m.group(1)) * _UNIT_S[m.group(2)]
    # Checked as a number first: a huge value would overflow timedelta before any comparison.
    if not 0 < seconds <= MAX_HORIZON.total_seconds():
        raise Problem(422, "Invalid request", f"{field} must be between 0 and 7 days", field=field,
                      kind="invalid-request")
    return timedelta(seconds=seconds)


@router.get("/spindles/{spindle_id}/prediction", response_model=PredictionPublic)
def prediction(spindle_id: str, layout: LayoutDep, session: SessionDep, _caller: Reader) -> PredictionPublic:
    require_spindle(layout, spindle_id)
    return prediction_view(layout, spindle_id, forecasts(session, [spindle_id]).get(spindle_id), datetime.now(UTC))


@router.get("/predictions", response_model=list[PredictionPublic])
def predictions(layout: LayoutDep, session: SessionDep, _caller: Reader, before: datetime | None = None,
                machine: str | None = None, row: Annotated[int | None, Query(ge=1)] = None
                ) -> list[PredictionPublic]:
    """Spindles predicted to run out before ``before`` (default: in the next 24 h), soonest first."""
    now = datetime.now(UTC)
    limit = query_time("before", before) or now + timedelta(hours=24)
    ids = [sid for sid, sp in layout.spindles.items()
           if (machine is None or sp.machine_id == machine) and (row is None or sp.row == row)]
    views = [prediction_view(layout, sid, model, now) for sid, model in forecasts(session, ids).items()]
    soon = [v for v in views if v.predicted_empty_at is not None and v.predicted_empty_at < limit]
    return sorted(soon, key=lambda v: v.predicted_empty_at or limit)


@router.get("/schedule", response_model=SchedulePublic)
def get_schedule(layout: LayoutDep, session: SessionDep, settings: SettingsDep, _caller: Reader,
                 horizon: str = "4h") -> SchedulePublic:
    """The replacement plan for the coming ``horizon``: visits in walking order (docs/forecasting.md)."""
    return build_plan(layout, forecasts(session, layout.spindles), settings, parse_duration(horizon, "horizon"))


@router.get("/schedule/next", response_model=VisitPublic | None)
def get_next(layout: LayoutDep, session: SessionDep, settings: SettingsDep, _caller: Reader,
             horizon: str = "24h") -> VisitPublic | None:
    """The most urgent visit (earliest due time) within ``horizon``; null when nothing is due."""
    plan = build_plan(layout, forecasts(session, layout.spindles), settings, parse_duration(horizon, "horizon"))
    return min(plan.visits, key=lambda v: v.due_at) if plan.visits else None
