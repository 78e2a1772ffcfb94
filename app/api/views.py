"""Public views the routes share, built from the domain's results (not a route: routes never import routes)."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

from app.core import schedule
from app.core.forecast import Filter, Forecast
from app.core.views import dues
from app.layout import Layout
from app.schemas import JobPublic, SchedulePublic, VisitPublic
from app.settings import ServiceSettings


def picture_url(measurement_id: int) -> str:
    """Where a stored reading's annotated picture is served (``GET /measurements/{id}/picture``)."""
    return f"/measurements/{measurement_id}/picture"


def build_plan(layout: Layout, models: dict[str, Filter], settings: ServiceSettings, horizon: timedelta,
               now: datetime | None = None, forecasts: dict[str, Forecast] | None = None) -> SchedulePublic:
    """The plan from every spindle's run-out model (``store.forecasts``); ``forecasts``: their forecasts,
    already computed at ``now`` (``app.core.views.forecasts_at``)."""
    now = now or datetime.now(UTC)
    visits = schedule.plan(dues(layout, models, now, forecasts), now, horizon,
                           timedelta(seconds=settings.safety_lead_s), timedelta(seconds=settings.group_window_s))
    return SchedulePublic(generated_at=now, horizon_s=horizon.total_seconds(), visits=[_visit(v) for v in visits])


def _visit(v: schedule.Visit) -> VisitPublic:
    return VisitPublic(machine=v.machine_id, row=v.row, column=v.column, due_at=v.due_at,
                       machine_stops_at=v.machine_stops_at,
                       jobs=[JobPublic(spindle=j.spindle_id, predicted_empty_at=j.empty_at, due_at=j.due_at)
                             for j in v.jobs])
