"""One JSON document for the operators' screen."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

from fastapi import APIRouter

from app.api.deps import LayoutDep, Reader, SessionDep, SettingsDep
from app.api.errors import problem_responses
from app.api.routes.predictions import build_plan
from app.schemas import DashboardMachine, DashboardPublic, WorkerPublic
from app.store import forecasts, last_measurement_at, margin_view, prediction_view, states, workers

router = APIRouter(tags=["dashboard"], responses=problem_responses(401, 422, 503))

# Which spindles need attention first: the emptiest states, then the least yarn left.
_URGENCY = {"empty": 0, "critical": 1, "low": 2, "stale": 3, "unknown": 4, "ok": 5}
ATTENTION_LIMIT = 20
PLAN_HORIZON = timedelta(hours=4)


@router.get("/dashboard", response_model=DashboardPublic)
def dashboard(layout: LayoutDep, session: SessionDep, settings: SettingsDep, _caller: Reader) -> DashboardPublic:
    now = datetime.now(UTC)
    found, models = states(session, layout.spindles), forecasts(session, layout.spindles)
    views = {sid: margin_view(layout, sid, found.get(sid), now, settings.stale_after_s, models.get(sid))
             for sid in layout.spindles}
    counts = {name: 0 for name in _URGENCY}
    for v in views.values():
        counts[v.status] += 1
    attention = sorted((v for v in views.values() if v.status in ("empty", "critical", "low", "stale")),
                       key=lambda v: (_URGENCY[v.status], v.margin_pct if v.margin_pct is not None else 0.0))
    machines = [DashboardMachine(id=m.id, row=m.row, column=m.column,
                                 spindles=[views[s] for s, sp in layout.spindles.items() if sp.machine_id == m.id])
                for m in sorted(layout.machines, key=lambda m: (m.row, m.column))]
    plan = build_plan(layout, models, settings, PLAN_HORIZON)
    soon = now + PLAN_HORIZON
    at_risk = sorted((p for p in (prediction_view(layout, sid, m, now) for sid, m in models.items())
                      if p.predicted_empty_at is not None and p.predicted_empty_at < soon),
                     key=lambda p: p.predicted_empty_at or soon)
    return DashboardPublic(
        generated_at=now, counts=counts, attention=attention[:ATTENTION_LIMIT], machines=machines,
        last_measurement_at=last_measurement_at(session),
        workers=[WorkerPublic.model_validate(w, from_attributes=True) for w in workers(session)],
        plan=plan.visits, at_risk=at_risk[:ATTENTION_LIMIT],
    )
