"""One JSON document for the operators' screen."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Annotated, Any

from fastapi import APIRouter, Header, Response

from app.api.deps import LayoutDep, Reader, SessionDep, SettingsDep
from app.api.errors import problem_responses
from app.api.etags import conditional, weak_etag
from app.api.views import build_plan
from app.core.views import forecasts_at, margin_view, prediction_view
from app.core.vocabulary import Status
from app.schemas import DashboardMachine, DashboardPublic, WorkerPublic
from app.store import forecasts, last_measurement_at, states, workers

router = APIRouter(tags=["dashboard"], responses=problem_responses(401, 422, 503))

# Which spindles need attention first: the emptiest states, then the least yarn left.
_URGENCY = {status: rank for rank, status in enumerate(Status)}  # the vocabulary lists them most urgent first
ATTENTION_LIMIT = 20
NEEDS_ATTENTION = frozenset({Status.EMPTY, Status.CRITICAL, Status.LOW, Status.STALE})
PLAN_HORIZON = timedelta(hours=4)
# What changes with the clock alone and not with the shop: left out of the ETag, so that a poll gets its
# 304 until a reading, a status, a forecast, a plan or a worker's report changes (the page ages readings
# itself from measured_at).
_CLOCK_ONLY: Any = {"generated_at": True, "attention": {"__all__": {"age_s"}},
                    "machines": {"__all__": {"spindles": {"__all__": {"age_s"}}}}}


@router.get("/dashboard", response_model=DashboardPublic)
def dashboard(layout: LayoutDep, session: SessionDep, settings: SettingsDep, _caller: Reader,
              if_none_match: Annotated[str | None, Header()] = None) -> Response:
    """The operators' screen in one document (the shop page, ``/ui``, polls it). A weak ETag names
    everything but the clock: a conditional poll gets 304 and no body until something changes."""
    view = _dashboard(layout, session, settings)
    return conditional(view.model_dump_json(), weak_etag(view.model_dump_json(exclude=_CLOCK_ONLY)), if_none_match)


def _dashboard(layout: LayoutDep, session: SessionDep, settings: SettingsDep) -> DashboardPublic:
    now = datetime.now(UTC)
    found, models = states(session, layout.spindles), forecasts(session, layout.spindles)
    made = forecasts_at(layout, models, now)  # once per spindle, for the views, the plan and the risks
    views = {sid: margin_view(layout, sid, found.get(sid), now, settings.stale_after_s, forecast=made.get(sid))
             for sid in layout.spindles}
    counts: dict[str, int] = {name: 0 for name in _URGENCY}
    for v in views.values():
        counts[v.status] += 1
    attention = sorted((v for v in views.values() if v.status in NEEDS_ATTENTION),
                       key=lambda v: (_URGENCY[v.status], v.margin_pct if v.margin_pct is not None else 0.0))
    machines = [DashboardMachine(id=m.id, row=m.row, column=m.column,
                                 spindles=[views[s] for s, sp in layout.spindles.items() if sp.machine_id == m.id])
                for m in sorted(layout.machines, key=lambda m: (m.row, m.column))]
    plan = build_plan(layout, models, settings, PLAN_HORIZON, now, made)
    soon = now + PLAN_HORIZON
    at_risk = sorted((p for p in (prediction_view(layout, sid, None, now, f) for sid, f in made.items())
                      if p.predicted_empty_at is not None and p.predicted_empty_at < soon),
                     key=lambda p: p.predicted_empty_at or soon)
    return DashboardPublic(
        generated_at=now, counts=counts, attention=attention[:ATTENTION_LIMIT], machines=machines,
        last_measurement_at=last_measurement_at(session),
        workers=[WorkerPublic.model_validate(w, from_attributes=True) for w in workers(session)],
        plan=plan.visits, at_risk=at_risk[:ATTENTION_LIMIT],
    )
