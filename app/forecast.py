"""Run-out forecasts per spindle: a pure, incremental model of how a package empties. No web or DB imports.

Physics: a running loom draws yarn at a roughly constant linear speed, so the package mass, and with it
``s = R^2 - r_core^2`` (mm^2), falls linearly in time while the machine runs and stays flat while it stands.
The model is a two-state Kalman filter on ``x = (s, v)`` with ``v = ds/dt`` (mm^2/h, negative while
consuming):

    s_k+1 = s_k + v_k dt,   v_k+1 = v_k + w   (w: a random walk, so speed changes and stops are followed)

Each reading ``R +- sigma_R`` becomes ``z = R^2 - r^2`` with ``sigma_z = 2 R sigma_R`` (first order). Why a
Kalman filter rather than a robust window fit: it is O(1) per reading with no history re-read (the service
updates it on every stored measurement), it weights every reading by its own uncertainty, and its
innovation gives the tests for outliers and bobbin changes for free. The paper's monocular reference fuses
measured diameters with a consumption-rate estimate in the same spirit.

- Outliers: a reading flagged by the measurement core (see ``DISTRUST_FLAGS``), or whose innovation is
  beyond ``OUTLIER_SIGMA`` standard deviations *downwards* (a package cannot lose yarn that fast), is not
  used; three consistent rejected readings in a row mean the model was wrong, and it restarts from them.
- Bobbin changes: a reading above the last filtered level by more than ``CHANGE_SIGMA`` sigmas and
  ``CHANGE_MIN_MM`` of radius (or an operator's replacement) restarts the series; the last speed is kept as
  the prior for the new bobbin, since the loom is the same. (Above the last level, not above the
  prediction: a stopped loom reads above the prediction too, but never above where it stood.)
- States: ``insufficient_data`` (fewer than 3 readings or under 20 minutes since the series began),
  ``new_bobbin`` (a series restarted within the last ``NEW_BOBBIN_H``), ``stopped`` (the rate is within
  noise of zero), ``consuming``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from datetime import datetime, timedelta
from typing import Literal

from app.yarn import BobbinSpec

State = Literal["consuming", "stopped", "new_bobbin", "insufficient_data"]

DISTRUST_FLAGS = frozenset({"left_right_disagree", "shape_inconsistent", "low_match_score"})
OUTLIER_SIGMA = 5.0
CHANGE_SIGMA = 6.0
CHANGE_MIN_MM = 2.0
RATE_NOISE_MM2_PER_H2 = 400.0  # random-walk density of the rate: how fast a loom's speed may drift
LEVEL_NOISE_MM2_SQ_PER_H = 25.0  # unmodelled wobble of s itself
INITIAL_RATE_SIGMA = 5000.0  # mm^2/h: a prior that says "anything from stopped to very fast"
MIN_READINGS, MIN_SPAN_H = 3, 1.0 / 3.0
NEW_BOBBIN_H = 0.5
STOPPED_SIGMA = 2.0  # |v| under this many sigmas (and under STOPPED_RATE) reads as stopped
STOPPED_RATE = 50.0  # mm^2/h
Z95 = 1.96
MAX_HORIZON_H = 24 * 365.0  # forecasts further out than a year are capped there


@dataclass(frozen=True)
class Reading:
    measured_at: datetime
    radius_mm: float
    uncertainty_mm: float
    core_radius_mm: float | None = None
    flags: tuple[str, ...] = ()


@dataclass(frozen=True)
class Filter:
    """The incremental state of one spindle's model; serialisable as plain numbers."""

    t: datetime | None = None  # time of the last accepted reading
    s: float = 0.0  # R^2 - r^2, mm^2
    v: float = 0.0  # ds/dt, mm^2/h
    p_ss: float = 0.0
    p_sv: float = 0.0
    p_vv: float = INITIAL_RATE_SIGMA**2
    readings: int = 0  # accepted readings in this series
    series_start: datetime | None = None
    last_rate: float | None = None  # the previous series' final rate: prior for a new bobbin
    rejected: tuple[tuple[str, float, float], ...] = ()  # recent outliers (iso time, z, sigma_z)
    changes: int = 0
    outliers: int = 0


@dataclass(frozen=True)
class Update:
    filter: Filter
    accepted: bool
    event: Literal["accepted", "outlier", "flagged", "bobbin_change", "restart"] = "accepted"


def _restart(f: Filter, t: datetime, z: float, var_z: float, change: bool) -> Filter:
    prior_rate = f.v if f.readings >= MIN_READINGS else f.last_rate
    v0 = prior_rate if prior_rate is not None else 0.0
    return Filter(t=t, s=z, v=v0, p_ss=var_z, p_sv=0.0,
                  p_vv=(INITIAL_RATE_SIGMA / 4) ** 2 if prior_rate is not None else INITIAL_RATE_SIGMA**2,
                  readings=1, series_start=t, last_rate=prior_rate, changes=f.changes + int(change),
                  outliers=f.outliers)


def _predict(f: Filter, t: datetime) -> tuple[float, float, float, float, float]:
    """(s, v, P_ss, P_sv, P_vv) propagated to time t."""
    assert f.t is not None
    dt = max((t - f.t).total_seconds() / 3600.0, 0.0)
    s = f.s + f.v * dt
    q_v, q_s = RATE_NOISE_MM2_PER_H2 * dt, LEVEL_NOISE_MM2_SQ_PER_H * dt
    p_ss = f.p_ss + 2 * dt * f.p_sv + dt * dt * f.p_vv + q_s + q_v * dt * dt / 3
    p_sv = f.p_sv + dt * f.p_vv + q_v * dt / 2
    p_vv = f.p_vv + q_v
    return s, f.v, p_ss, p_sv, p_vv


def observe(f: Filter, r: Reading, spec: BobbinSpec) -> Update:
    """Fold one reading into the model (O(1), no history)."""
    core = r.core_radius_mm if r.core_radius_mm is not None else spec.core_radius_mm
    z = r.radius_mm**2 - core**2
    var_z = (2 * r.radius_mm * max(r.uncertainty_mm, 0.01)) ** 2
    if set(r.flags) & DISTRUST_FLAGS:
        return Update(replace(f, outliers=f.outliers + 1), False, "flagged")
    if f.t is None:
        return Update(_restart(f, r.measured_at, z, var_z, change=False), True, "restart")
    if r.measured_at <= f.t:
        return Update(f, False, "outlier")  # out of order: history, not news
    s, v, p_ss, p_sv, p_vv = _predict(f, r.measured_at)
    innov_var = p_ss + var_z
    innov = z - s
    sigma = math.sqrt(innov_var)
    # A change puts the radius above where the package *was* (not merely above the prediction: a loom that
    # stops also reads above the prediction, but never above its last level).
    rise = z - f.s
    radius_jump = r.radius_mm - math.sqrt(max(f.s, 0.0) + core**2)
    if rise > CHANGE_SIGMA * math.sqrt(f.p_ss + var_z) and radius_jump > CHANGE_MIN_MM:
        return Update(_restart(f, r.measured_at, z, var_z, change=True), True, "bobbin_change")
    if innov < -OUTLIER_SIGMA * sigma:
        rejected = (*f.rejected[-2:], (r.measured_at.isoformat(), z, math.sqrt(var_z)))
        if len(rejected) == 3 and _consistent(rejected):
            return Update(_restart(replace(f, rejected=()), r.measured_at, z, var_z, change=False), True, "restart")
        return Update(replace(f, rejected=rejected, outliers=f.outliers + 1), False, "outlier")
    k_s, k_v = p_ss / innov_var, p_sv / innov_var
    new = replace(
        f, t=r.measured_at, s=s + k_s * innov, v=v + k_v * innov,
        p_ss=(1 - k_s) * p_ss, p_sv=(1 - k_s) * p_sv, p_vv=p_vv - k_v * p_sv,
        readings=f.readings + 1, rejected=(),
    )
    return Update(new, True)


def _consistent(rejected: tuple[tuple[str, float, float], ...]) -> bool:
    """Three rejected readings that agree with each other (a straight, falling line within their noise)."""
    zs = [z for _, z, _ in rejected]
    sig = max(s for _, _, s in rejected)
    return max(zs) - min(zs) < 6 * sig + 0.2 * abs(zs[0]) and zs[-1] <= zs[0] + 3 * sig


def replaced(f: Filter, at: datetime) -> Filter:
    """An operator recorded a bobbin change: the next reading starts a new series."""
    prior = f.v if f.readings >= MIN_READINGS else f.last_rate
    return Filter(last_rate=prior, changes=f.changes + 1, outliers=f.outliers, series_start=at)


@dataclass(frozen=True)
class Forecast:
    state: State
    margin_mm: float | None
    rate_mm2_per_h: float | None
    rate_g_per_h: float | None
    rate_m_per_min: float | None
    empty_at: datetime | None
    empty_interval: tuple[datetime, datetime] | None
    low_at: datetime | None
    critical_at: datetime | None
    readings: int
    changes: int
    outliers: int
    notes: list[str] = field(default_factory=list)


def _crossing(f: Filter, s_level: float, now: datetime) -> tuple[datetime | None, tuple[datetime, datetime] | None]:
    """When s falls to s_level, with a 95 % interval (delta method on t = (s - level) / -v)."""
    if f.t is None or f.v >= 0:
        return None, None
    if f.s <= s_level:
        return f.t, (f.t, f.t)
    hours = min((f.s - s_level) / -f.v, MAX_HORIZON_H)  # a near-zero rate must not overflow the time
    # var(t) = (1/v)^2 var(s) + ((s - level)/v^2)^2 var(v) + 2 (1/-v)((s - level)/v^2) cov(s, v)
    a, b = 1.0 / -f.v, (f.s - s_level) / (f.v * f.v)
    var = a * a * f.p_ss + b * b * f.p_vv + 2 * a * b * f.p_sv
    sd = math.sqrt(max(var, 0.0))
    at = f.t + timedelta(hours=hours)
    lo = f.t + timedelta(hours=min(max(hours - Z95 * sd, 0.0), MAX_HORIZON_H))
    hi = f.t + timedelta(hours=min(hours + Z95 * sd, MAX_HORIZON_H))
    return at, (lo, hi)


def forecast(f: Filter, spec: BobbinSpec, now: datetime) -> Forecast:
    """What the model says at time ``now`` (predictions extrapolate from the last accepted reading)."""
    if f.t is None:
        return Forecast("insufficient_data", None, None, None, None, None, None, None, None, 0, f.changes,
                        f.outliers)
    core = spec.core_radius_mm
    radius = math.sqrt(max(f.s, 0.0) + core**2)
    span_h = (f.t - f.series_start).total_seconds() / 3600 if f.series_start else 0.0
    state: State
    if f.readings < MIN_READINGS or span_h < MIN_SPAN_H:
        state = "new_bobbin" if f.changes and span_h < NEW_BOBBIN_H else "insufficient_data"
    elif abs(f.v) < max(STOPPED_SIGMA * math.sqrt(f.p_vv), STOPPED_RATE) or f.v >= 0:
        state = "stopped"
    elif f.changes and span_h < NEW_BOBBIN_H:
        state = "new_bobbin"
    else:
        state = "consuming"
    rate = f.v if state != "insufficient_data" else None
    g_per_h = None if rate is None else -rate * math.pi * spec.package_height_mm * spec.density_g_cm3 / 1000.0
    m_per_min = None if g_per_h is None else g_per_h / spec.tex * 1000.0 / 60.0
    full = spec.full_radius_mm**2 - core**2
    empty_s = max((core + spec.empty_margin_mm) ** 2 - core**2, 0.0)
    consuming = state in ("consuming", "new_bobbin") and f.v < 0
    empty_at, interval = _crossing(f, empty_s, now) if consuming else (None, None)
    low_at = _crossing(f, full * spec.low_pct / 100.0, now)[0] if consuming else None
    crit_at = _crossing(f, full * spec.critical_pct / 100.0, now)[0] if consuming else None
    return Forecast(state, radius - core, rate, g_per_h, m_per_min, empty_at, interval, low_at, crit_at,
                    f.readings, f.changes, f.outliers)


def to_json(f: Filter) -> dict[str, object]:
    """The filter as JSON-able data (for the store)."""
    return {
        "t": f.t.isoformat() if f.t else None, "s": f.s, "v": f.v, "p_ss": f.p_ss, "p_sv": f.p_sv, "p_vv": f.p_vv,
        "readings": f.readings, "series_start": f.series_start.isoformat() if f.series_start else None,
        "last_rate": f.last_rate, "rejected": [list(r) for r in f.rejected], "changes": f.changes,
        "outliers": f.outliers,
    }


def from_json(data: dict[str, object] | None) -> Filter:
    if not data:
        return Filter()

    def when(key: str) -> datetime | None:
        value = data.get(key)
        return datetime.fromisoformat(str(value)) if value else None

    def num(key: str) -> float:
        value = data[key]
        assert isinstance(value, int | float)
        return float(value)

    rejected_raw = data.get("rejected") or []
    assert isinstance(rejected_raw, list)
    last_rate = data.get("last_rate")
    return Filter(
        t=when("t"), s=num("s"), v=num("v"), p_ss=num("p_ss"), p_sv=num("p_sv"), p_vv=num("p_vv"),
        readings=int(num("readings")), series_start=when("series_start"),
        last_rate=float(last_rate) if isinstance(last_rate, int | float) else None,
        rejected=tuple((str(a), float(b), float(c)) for a, b, c in rejected_raw),
        changes=int(num("changes")), outliers=int(num("outliers")),
    )
