"""The views the API serves, built from the domain's results (pure): a spindle's margin for the MES and the
operators, its run-out prediction, and the run-outs the replacement plan is made from. Storage loads the
inputs (``app.store``); the routes serialise what these return.
"""

from __future__ import annotations

from datetime import datetime
from typing import Protocol

from app.contract import as_utc
from app.core import forecast as fc
from app.core import schedule
from app.core.vocabulary import Status
from app.core.yarn import margin_pct, remaining_length_m, remaining_mass_g, status_of
from app.layout import Layout
from app.schemas import MarginPublic, PredictionPublic


def forecasts_at(layout: Layout, models: dict[str, fc.Filter], now: datetime) -> dict[str, fc.Forecast]:
    """Every spindle's forecast at ``now``, once: a view of many spindles (the dashboard) gives these to
    each view below instead of having each compute its own."""
    return {sid: fc.forecast(model, layout.spindles[sid].spec, now) for sid, model in models.items()
            if sid in layout.spindles}


def prediction_view(layout: Layout, spindle_id: str, model: fc.Filter | None, now: datetime,
                    forecast: fc.Forecast | None = None) -> PredictionPublic:
    """The run-out forecast of one spindle (pure); ``forecast``: already computed at ``now``."""
    sp = layout.spindles[spindle_id]
    f = forecast or fc.forecast(model or fc.Filter(), sp.spec, now)
    return PredictionPublic(
        spindle=spindle_id, machine=sp.machine_id, position=sp.position, state=f.state,
        margin_mm=None if f.margin_mm is None else round(f.margin_mm, 3),
        rate_mm2_per_h=None if f.rate_mm2_per_h is None else round(f.rate_mm2_per_h, 2),
        rate_g_per_h=None if f.rate_g_per_h is None else round(f.rate_g_per_h, 2),
        rate_m_per_min=None if f.rate_m_per_min is None else round(f.rate_m_per_min, 3),
        predicted_empty_at=f.empty_at, predicted_empty_interval=list(f.empty_interval) if f.empty_interval else None,
        low_at=f.low_at, critical_at=f.critical_at, readings=f.readings, bobbin_changes=f.changes,
        outliers=f.outliers,
    )


class StateView(Protocol):
    """What the margin view reads of a spindle's state: a SpindleState, or a row of ``margin_inputs``."""

    measurement_id: int
    measured_at: datetime
    radius_mm: float
    core_radius_mm: float | None
    uncertainty_mm: float
    flags: list[str]
    method: str
    source: str
    shape: str | None
    half_angle_deg: float | None


def margin_view(layout: Layout, spindle_id: str, state: StateView | None, now: datetime,
                stale_after_s: float, model: fc.Filter | None = None, forecast: fc.Forecast | None = None
                ) -> MarginPublic:
    """The MES view of one spindle from its latest state, the layout's bobbin type and its run-out model
    (pure); ``forecast``: the model's forecast, already computed at ``now``."""
    f = None
    if forecast is not None or model is not None:
        f = forecast or fc.forecast(model or fc.Filter(), layout.spindles[spindle_id].spec, now)
    view = _margin_view(layout, spindle_id, state, now, stale_after_s, None if f is None else f.tube_mm)
    if f is not None:
        view.prediction_state = f.state
        view.predicted_empty_at = f.empty_at
        view.predicted_empty_interval = list(f.empty_interval) if f.empty_interval else None
    return view


def _margin_view(layout: Layout, spindle_id: str, state: StateView | None, now: datetime,
                 stale_after_s: float, tube_mm: float | None = None) -> MarginPublic:
    """``tube_mm``: the spindle's tube as its readings measured it (``forecast.tube_mm``), which the margin is
    taken to where known: the same core for every reading, and the one the run-out is forecast at. Else the
    latest reading's measured core, else the bobbin type's."""
    sp = layout.spindles[spindle_id]
    if state is None:
        return MarginPublic(spindle=spindle_id, machine=sp.machine_id, position=sp.position, status=Status.UNKNOWN,
                            radius_mm=None, core_radius_mm=None, margin_mm=None, margin_pct=None,
                            remaining_mass_g=None, remaining_length_m=None, uncertainty_mm=None, measured_at=None,
                            age_s=None, method=None, source=None, flags=[])
    measured_at = as_utc(state.measured_at)
    age = max((now - measured_at).total_seconds(), 0.0)
    core = tube_mm if tube_mm is not None else (
        state.core_radius_mm if state.core_radius_mm is not None else sp.spec.core_radius_mm)
    margin = state.radius_mm - core
    pct = margin_pct(state.radius_mm, core, sp.spec)
    mass = remaining_mass_g(state.radius_mm, core, sp.spec, state.half_angle_deg)
    status = status_of(margin, pct, age, sp.spec, stale_after_s)
    return MarginPublic(
        spindle=spindle_id, machine=sp.machine_id, position=sp.position, status=status,
        radius_mm=round(state.radius_mm, 3), core_radius_mm=round(core, 3), margin_mm=round(margin, 3),
        margin_pct=round(pct, 2), remaining_mass_g=round(mass, 1),
        remaining_length_m=round(remaining_length_m(mass, sp.spec), 1), uncertainty_mm=round(state.uncertainty_mm, 4),
        measured_at=measured_at, age_s=round(age, 1), method=state.method, source=state.source,
        flags=list(state.flags or []), shape=state.shape,
        half_angle_deg=None if state.half_angle_deg is None else round(state.half_angle_deg, 3),
    )


def dues(layout: Layout, models: dict[str, fc.Filter], now: datetime,
         forecasts: dict[str, fc.Forecast] | None = None) -> list[schedule.Due]:
    """Every spindle with a predicted run-out, as input to the replacement plan (pure); ``forecasts``: the
    models' forecasts, already computed at ``now`` (``forecasts_at``)."""
    out = []
    made = forecasts if forecasts is not None else forecasts_at(layout, models, now)  # spindles of the layout only
    for sid, f in made.items():
        sp = layout.spindles[sid]
        if f.empty_at is not None:
            low = f.empty_interval[0] if f.empty_interval else f.empty_at
            out.append(schedule.Due(sid, sp.machine_id, sp.row, sp.column, f.empty_at, low))
    return out
