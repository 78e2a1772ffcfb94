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

- Outliers: a reading flagged by the measurement core (see ``app.core.vocabulary.DISTRUSTED``), or whose innovation is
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

from app.core.vocabulary import DISTRUSTED, PredictionState
from app.core.yarn import BobbinSpec

# Readings with a DISTRUSTED flag are used with FLAG_NOISE times their stated sigma (not dropped: a flagged
# reading still says roughly where the package is, and the first reading after a swap is often flagged).
FLAG_NOISE = 2.5
OUTLIER_SIGMA = 5.0
CHANGE_SIGMA = 6.0
CHANGE_MIN_MM = 2.0
# A rise this unmistakable is a change at once, without waiting for a second reading: up to at least
# UNMISTAKABLE_FULL of a full package, by at least UNMISTAKABLE_RISE of one (a gross upward outlier of
# 2-20 mm of radius cannot do both).
UNMISTAKABLE_FULL, UNMISTAKABLE_RISE = 0.8, 0.5
DRAWN_FROM_MIN_FULL = 0.1  # see _drawn_from: the next reading must show this share of a full package
RAN_OUT_RATE_REL = 0.2  # see _ran_out_unseen: the rate known within this share, and slower by it still ran out
ABOVE_OLD_MIN_FULL = 0.25  # see _above_old: the loss the MES's running hours demand, as a share of a package
RATE_NOISE_MM2_PER_H2 = 400.0  # random-walk density of the rate: how fast a loom's speed may drift
LEVEL_NOISE_MM2_SQ_PER_H = 25.0  # unmodelled wobble of s itself
INITIAL_RATE_SIGMA = 20000.0  # mm^2/h: "anything from stopped to a full package in 45 minutes"
PRIOR_RATE_REL_SIGMA = 0.5  # a new bobbin's rate prior: the loom's last rate, within 50 % (it may be wrong)
PRIOR_FORECAST_REL_SIGMA = 0.3  # ... as the forecast of a bobbin read once or twice uses it
RATE_KNOWN_REL = 1.0  # a rate whose 1-sigma band excludes zero gives a forecast (with an interval to match)
STOP_SIGMA = 3.0  # an interval that fell this many sigmas less than running would have: the loom stood
STOOD_FRACTION = 0.3  # ... and fell less than this share of it: it stands now
MIN_READINGS = 3
NEW_BOBBIN_H = 0.5
# Downtime: the share of time a loom stands, learned per spindle, shrunk towards a prior while little has
# been seen (PRIOR_DOWN_H hours of it at PRIOR_DOWN_FRACTION); a stop's mean length likewise.
PRIOR_DOWN_FRACTION, PRIOR_DOWN_H = 0.15, 4.0
PRIOR_STOP_H, PRIOR_STOPS = 0.5, 2.0
Z95 = 1.96
STOPS_TAIL = 3.5
# The rate is never taken as known better than this in the interval: speeds drift by up to 8 %, and short
# stops hidden between visits bias a few series' rates slow (the 5th percentile of estimated/true is 0.64).
RATE_FLOOR_REL = 0.2
MAX_HORIZON_H = 24 * 365.0  # forecasts further out than a year are capped there
RECENT_READINGS = 2  # the series' last accepted readings a rise is tested against (see _above_recent)
FASTEST_PACKAGE_H = 0.75  # the fastest a loom empties a full package (issue 12: 45 min to 30 h of running)


@dataclass(frozen=True)
class Reading:
    measured_at: datetime
    radius_mm: float
    uncertainty_mm: float
    core_radius_mm: float | None = None  # where the reading measured it: what the spindle's tube is learned from
    flags: tuple[str, ...] = ()


@dataclass(frozen=True)
class Filter:
    """The incremental state of one spindle's model; serialisable as plain numbers."""

    t: datetime | None = None  # time of the last accepted reading
    s: float = 0.0  # R^2 - r^2, mm^2
    v: float = 0.0  # ds/dt while running, mm^2/h
    p_ss: float = 0.0
    p_sv: float = 0.0
    p_vv: float = INITIAL_RATE_SIGMA**2
    readings: int = 0  # accepted readings in this series
    series_start: datetime | None = None
    last_rate: float | None = None  # the previous series' final rate: prior for a new bobbin
    rejected: tuple[tuple[str, float, float], ...] = ()  # recent outliers (iso time, z, sigma_z)
    changes: int = 0
    outliers: int = 0
    pending: tuple[str, float, float] | None = None  # a rise waiting for the next reading (iso time, z, var)
    stood_since: datetime | None = None  # the readings say the loom stands, since about then
    seen_h: float = 0.0  # hours between readings looked at (for the downtime share)
    down_h: float = 0.0  # of which the loom stood
    stops: int = 0  # stops seen
    # The MES's word (PUT /machines/{id}/state): the loom stands since then, and hours it stood after t in stops
    # that have ended (drawn nothing then: the running prediction skips them).
    machine_stood_since: datetime | None = None
    hold_h: float = 0.0
    learned: int = 0  # running intervals this series has learned its rate from
    # The MES has reported this loom's state: hours the loom ran between readings are then known, not guessed
    # (a stop hidden between visits can no longer explain a level the running loom could not have left).
    mes_seen: bool = False
    last_rate_known: bool = False  # last_rate was known within RAN_OUT_RATE_REL (see _known_rate)
    recent: tuple[tuple[str, float, float], ...] = ()  # the series' last accepted readings (iso time, z, var_z)
    # The spindle's tube as its readings measured it: the sum and count of the measured cores taken (``tube_mm``,
    # ``_learn_tube``). Kept across bobbin changes (a spindle holds one tube type); the level's zero is at this core.
    core_sum_mm: float = 0.0
    cores: int = 0


@dataclass(frozen=True)
class Update:
    filter: Filter
    accepted: bool
    event: Literal["accepted", "outlier", "bobbin_change", "restart", "pending", "stood"] = "accepted"
    change: Change | None = None  # event bobbin_change: what decided it


@dataclass(frozen=True)
class Change:
    """A detected bobbin change and its evidence."""

    changed_at: datetime  # the first reading of the new bobbin
    before_radius_mm: float  # the level the spindle stood at
    after_radius_mm: float  # the new bobbin's first reading
    confirmed_by_next: bool  # False: unmistakable at once (up to a nearly full package)


def _running_rate(f: Filter) -> float | None:
    """The series' rate when it is known (this series' or, for a new bobbin, the loom's last)."""
    return f.v if f.readings >= MIN_READINGS else f.last_rate


def _own_rate_known(f: Filter) -> bool:
    """Whether the series has learned its rate from at least one interval, within ``RAN_OUT_RATE_REL``."""
    return f.learned >= 1 and f.v < 0 and math.sqrt(f.p_vv) <= RAN_OUT_RATE_REL * -f.v


def _running_rate_known(f: Filter) -> bool:
    """Whether ``_running_rate`` (the next series' prior) is known within ``RAN_OUT_RATE_REL``."""
    if f.readings >= MIN_READINGS:
        return _own_rate_known(f)
    return f.last_rate_known and f.last_rate is not None


def _restart(f: Filter, t: datetime, z: float, var_z: float, change: bool) -> Filter:
    prior_rate = _running_rate(f)
    v0 = prior_rate if prior_rate is not None else 0.0
    p_vv = (PRIOR_RATE_REL_SIGMA * v0) ** 2 + 100.0**2 if prior_rate is not None else INITIAL_RATE_SIGMA**2
    return Filter(t=t, s=z, v=v0, p_ss=var_z, p_sv=0.0, p_vv=p_vv, readings=1, series_start=t,
                  last_rate=prior_rate, changes=f.changes + int(change), outliers=f.outliers,
                  seen_h=f.seen_h, down_h=f.down_h, stops=f.stops, machine_stood_since=f.machine_stood_since,
                  mes_seen=f.mes_seen, last_rate_known=_running_rate_known(f), recent=((t.isoformat(), z, var_z),),
                  core_sum_mm=f.core_sum_mm, cores=f.cores)


def _predict(f: Filter, t: datetime) -> tuple[float, float, float, float, float]:
    """(s, v, P_ss, P_sv, P_vv) propagated to time t, the loom running."""
    assert f.t is not None
    dt = max((t - f.t).total_seconds() / 3600.0, 0.0)
    s = f.s + f.v * dt
    q_v, q_s = RATE_NOISE_MM2_PER_H2 * dt, LEVEL_NOISE_MM2_SQ_PER_H * dt
    p_ss = f.p_ss + 2 * dt * f.p_sv + dt * dt * f.p_vv + q_s + q_v * dt * dt / 3
    p_sv = f.p_sv + dt * f.p_vv + q_v * dt / 2
    p_vv = f.p_vv + q_v
    return s, f.v, p_ss, p_sv, p_vv


TUBE_GATE_MM = 2.0  # a measured core this far from the tube learned from three or more is not taken (a misread)
TUBE_PRIOR = 3  # the configured core counts as this many measurements until the readings' own outweigh it


def tube_mm(f: Filter, spec: BobbinSpec) -> float:
    """The spindle's tube radius (mm): the configured core, moved towards the measured ones as they come (a mean
    in which the configured core counts ``TUBE_PRIOR`` times)."""
    return (TUBE_PRIOR * spec.core_radius_mm + f.core_sum_mm) / (TUBE_PRIOR + f.cores)


def _learn_tube(f: Filter, measured_mm: float | None, spec: BobbinSpec) -> Filter:
    """``f`` with a measured core taken into its tube, every stored level moved with the tube's square so that
    each still reads the same radius (z = R^2 - r_tube^2); unchanged where none was measured or it is a misread
    (``TUBE_GATE_MM`` from a tube learned from ``TUBE_PRIOR`` or more)."""
    if measured_mm is None or measured_mm <= 0.0:
        return f
    before = tube_mm(f, spec)
    if f.cores >= TUBE_PRIOR and abs(measured_mm - before) > TUBE_GATE_MM:
        return f
    f = replace(f, core_sum_mm=f.core_sum_mm + measured_mm, cores=f.cores + 1)
    shift = before**2 - tube_mm(f, spec) ** 2
    if f.t is None or shift == 0.0:
        return f

    def moved(entries: tuple[tuple[str, float, float], ...]) -> tuple[tuple[str, float, float], ...]:
        return tuple((at, z + shift, var) for at, z, var in entries)

    pending = None if f.pending is None else (f.pending[0], f.pending[1] + shift, f.pending[2])
    return replace(f, s=f.s + shift, pending=pending, rejected=moved(f.rejected), recent=moved(f.recent))


def observe(f: Filter, r: Reading, spec: BobbinSpec) -> Update:
    """Fold one reading into the model (O(1), no history). What the MES said of the loom is in the filter
    (``machine_state``)."""
    # The level is R^2 less the spindle's tube's square for every reading: the tube learned from the readings that
    # measured it (``_learn_tube``, ``tube_mm``; the configured core until one has), not the reading's own core. On
    # the ~15 % of readings that measure it, their own core would move the level by (r_tube^2 - r_measured^2) and
    # back, and a configured core 2 mm under the tube took the benchmark's false changes from 10 to 96
    # (docs/benchmarks.md).
    f = _learn_tube(f, r.core_radius_mm, spec)
    core = tube_mm(f, spec)
    z = r.radius_mm**2 - core**2
    var_z = (2 * max(r.radius_mm, core) * max(r.uncertainty_mm, 0.01)) ** 2
    if set(r.flags) & DISTRUSTED:
        var_z *= FLAG_NOISE**2  # used, with more noise: never trusted to start a change on its own
    if f.t is None:
        return Update(_restart(f, r.measured_at, z, var_z, change=False), True, "restart")
    if r.measured_at <= f.t:
        return Update(f, False, "outlier")  # out of order: history, not news
    full = max(spec.full_radius_mm**2 - core**2, 1.0)
    # A change puts the radius above where the package *was*: the last level, which does not follow the
    # falling prediction while the loom stands (so a stopped loom's flat readings never look like one).
    rise = z - f.s
    radius_jump = r.radius_mm - math.sqrt(max(f.s, 0.0) + core**2)
    if _rises(f, z, var_z) and radius_jump > CHANGE_MIN_MM and _above_recent(f, z, var_z, full):
        if z >= UNMISTAKABLE_FULL * full and rise >= UNMISTAKABLE_RISE * full:
            before = math.sqrt(max(f.s, 0.0) + core**2)
            return Update(_restart(replace(f, pending=None), r.measured_at, z, var_z, change=True), True,
                          "bobbin_change", Change(r.measured_at, before, r.radius_mm, False))
        if f.pending is not None and _confirms(f.pending, z, var_z):
            return _pending_confirmed(f, r.measured_at, z, var_z, spec, core)
        # One reading up is an outlier as often as a swap: wait for the next to agree (a change is then
        # reported one reading late, never twice).
        return Update(replace(f, pending=(r.measured_at.isoformat(), z, var_z)), False, "pending")
    if f.pending is None and _ran_out_unseen(f, r.measured_at, z, var_z, full, core):
        return Update(replace(f, pending=(r.measured_at.isoformat(), z, var_z)), False, "pending")
    if f.pending is not None:
        at, pz, pvar = f.pending
        if _drawn_from(f, at, pz, pvar, r.measured_at, z, var_z, full, core):
            return _pending_confirmed(f, r.measured_at, z, var_z, spec, core)
        f = replace(f, pending=None, outliers=f.outliers + 1)  # the reading before rose alone: an outlier
    return _fold(f, r.measured_at, z, var_z, spec)


def _rises(f: Filter, z: float, var_z: float) -> bool:
    """Whether ``z`` stands above the last level by ``CHANGE_SIGMA`` (the level's and the reading's noise)."""
    return z - f.s > CHANGE_SIGMA * math.sqrt(f.p_ss + var_z)


def _above_recent(f: Filter, z: float, var_z: float, full: float) -> bool:
    """Whether ``z`` also stands above the series' last accepted reading by ``CHANGE_SIGMA`` (both readings'
    noise), and above the one before it where the last fell from it faster than the loom draws.

    The filtered level can sink below what the package shows: a loom that stands through patrol visits a few
    minutes apart draws too little in each to be judged standing, so the prediction keeps pulling the level
    down (most of all through a flagged reading, whose weight is small); and a downward outlier in a series'
    first readings (where a rate is still a guess and none is rejected) becomes the level. The next plain
    reading then rises above the level by several mm, the one after it confirms, and a false change is
    reported. A new bobbin stands above the old one's last reading, and above the one before unless the loom
    drew the old one down between them (a fast loom: a package in under an hour, a reading from two visits ago
    may stand above the new bobbin). On the forecasting benchmark's histories this took the false changes
    without the MES from 0.57-0.94 to about 0.2 per 1,000 readings, and lost no swap (docs/benchmarks.md)."""
    if not f.recent:
        return True
    _, last_z, last_var = f.recent[-1]
    if z - last_z <= CHANGE_SIGMA * math.sqrt(last_var + var_z):
        return False
    if len(f.recent) < 2:
        return True
    (before_at, before_z, before_var), last_at = f.recent[-2], f.recent[-1][0]
    dt = max((datetime.fromisoformat(last_at) - datetime.fromisoformat(before_at)).total_seconds() / 3600.0, 0.0)
    v = _rate_before_last(f)
    fastest = ((1.0 + RAN_OUT_RATE_REL) * v if v is not None else -full / FASTEST_PACKAGE_H) * dt
    dipped = last_z < before_z + fastest - 3.0 * math.sqrt(before_var + last_var)
    return not dipped or z - before_z > CHANGE_SIGMA * math.sqrt(before_var + var_z)


def _rate_before_last(f: Filter) -> float | None:
    """The running rate known within ``RAN_OUT_RATE_REL`` without the last reading's word on it: a series that
    has learned from one interval only learned it from that reading (a downward outlier as a new bobbin's
    second reading taught it five times the loom's rate), so the loom's last rate comes first there."""
    if f.learned <= 1 and f.last_rate_known and f.last_rate is not None and f.last_rate < 0:
        return f.last_rate
    return f.v if f.learned >= 2 and _own_rate_known(f) else None


def _pending_confirmed(f: Filter, t: datetime, z: float, var_z: float, spec: BobbinSpec, core: float) -> Update:
    """The pending rise was a bobbin change: the new series starts at it, and this reading is its second."""
    assert f.pending is not None
    at, pz, pvar = f.pending
    changed_at = datetime.fromisoformat(at)
    first = _restart(replace(f, pending=None), changed_at, pz, pvar, change=True)
    before = math.sqrt(max(f.s, 0.0) + core**2)
    return Update(_fold(first, t, z, var_z, spec).filter, True, "bobbin_change",
                  Change(changed_at, before, math.sqrt(max(pz, 0.0) + core**2), True))


def _drawn_from(f: Filter, at: str, pz: float, pvar: float, t: datetime, z: float, var_z: float,
                full: float, core: float) -> bool:
    """A rise the next reading did not repeat is still a change when the old bobbin cannot explain it: after
    a gap (the robot charging) in which the loom, at its well-known rate, would have emptied the old bobbin,
    and with the next reading exactly where the risen one is after the loom drew at that rate. (Without the
    gap condition this caught a few more late-read swaps but doubled the false changes.)"""
    v = _known_rate(f)
    if f.t is None or v is None:
        return False
    pending_at = datetime.fromisoformat(at)
    gap = max((pending_at - f.t).total_seconds() / 3600.0, 0.0)
    no_rise = not _rises(f, pz, pvar)  # set by _ran_out_unseen, not by a rise
    if f.s + v * gap > 0 and not (f.mes_seen and no_rise and _above_old(f, v, pending_at, pz, pvar, full, core)):
        return False  # the old bobbin, running, would still hold yarn: a standing loom explains the level
    dt = max((t - pending_at).total_seconds() / 3600.0, 0.0)
    tol = 3.0 * math.sqrt(pvar + var_z + (dt * RAN_OUT_RATE_REL * v) ** 2)
    drawn_to = abs(z - (pz + v * dt)) < tol  # where the risen one is after the loom drew at its rate
    if not _holds_yarn(z, var_z, full):
        # A bare core reads like anything drawn down to nothing, an upward outlier on an empty spindle too. It
        # confirms only a rise that was a new bobbin beyond doubt: the gap before it was long enough to draw a
        # full package down to it (at the fast end of the rate), and the loom has drawn it to the core since.
        emptied = pz + (1.0 - RAN_OUT_RATE_REL) * v * dt < 0
        return (drawn_to or emptied) and full + (1.0 + RAN_OUT_RATE_REL) * v * _running_h(f, pending_at) < pz
    return drawn_to


def _known_rate(f: Filter) -> float | None:
    """The running rate where it is known within ``RAN_OUT_RATE_REL``: the series' own, learned from at least
    one interval; or, before the series has learned its own from two, the loom's last (``last_rate``) where
    that was so known. A fast loom can empty a new bobbin and take a third within one charging gap: the series
    then one reading old has no rate of its own, but its loom's is the one it had a reading ago (same yarn,
    same package: the same mm^2/h). The loom's counts too after the series has learned, where its own rate was
    reopened (a restart on two readings far below the prediction opens it to 50 %) and its own estimate is
    within ``RAN_OUT_RATE_REL`` of the loom's: it does not dispute it (the forecasting benchmark, seed 5: a swap
    in a charging gap on such a series was never found). None otherwise."""
    if _own_rate_known(f):
        return f.v
    if f.last_rate_known and f.last_rate is not None and f.last_rate < 0 and (
            f.learned < 2 or abs(f.v - f.last_rate) <= RAN_OUT_RATE_REL * -f.last_rate):
        return f.last_rate
    return None


def _holds_yarn(z: float, var_z: float, full: float) -> bool:
    """Whether a reading (``z = R^2 - r^2``) stands clearly above a bare core: by 6 sigma and a tenth of a full
    package. A bare core (an empty spindle standing) reads like anything drawn down to nothing."""
    return z >= max(CHANGE_SIGMA * math.sqrt(var_z), DRAWN_FROM_MIN_FULL * full)


def _running_h(f: Filter, t: datetime) -> float:
    """Hours the loom ran between the last reading and ``t``: the wall time less what the MES says it stood
    (ended stops, and the one it is in)."""
    assert f.t is not None
    wall_dt = max((t - f.t).total_seconds() / 3600.0, 0.0)
    standing_h = 0.0 if f.machine_stood_since is None else max((t - max(f.machine_stood_since, f.t))
                                                                  .total_seconds() / 3600.0, 0.0)
    return max(wall_dt - f.hold_h - standing_h, 0.0)


def _ran_out_unseen(f: Filter, t: datetime, z: float, var_z: float, full: float, core: float) -> bool:
    """A reading with yarn on it where the old bobbin, at its well-known rate and for the hours the loom ran,
    would have emptied well before: a new bobbin, drawn down below the old one's last level while the robot was
    away (no rise shows it). It waits for the next reading as a rise does, and ``_drawn_from`` confirms it.

    A stop hidden in the gap explains the same level, and the next reading too; the MES's word on the loom's
    stops takes that out (``_running_h``). Without it this trades a few false changes for half the missed
    ones (the forecasting benchmark, seed 5: 23 -> 16 missed, 31 -> 34 false; seed 6: 14 -> 8, 36 -> 43)."""
    v = _known_rate(f)
    if f.t is None or v is None or not _holds_yarn(z, var_z, full):
        return False  # no rate to say the old bobbin ran out, or a bare core (or too noisy to say it is not)
    # Even at the slow end of the rate (speeds drift by up to 8 %), the old bobbin ran empty in the interval.
    ran_out = f.s + (1.0 - RAN_OUT_RATE_REL) * v * _running_h(f, t) < 0
    return ran_out or (f.mes_seen and _above_old(f, v, t, z, var_z, full, core))


def _above_old(f: Filter, v: float, t: datetime, z: float, var_z: float, full: float, core: float) -> bool:
    """With the MES's word on the loom's stops: a reading that shows less than half of what the old bobbin must
    have lost in the hours the loom ran, even at the slow end of its rate, where that is a good part of a
    package. A new bobbin drawn down to about the old one's last level while the robot charged shows no rise,
    and without the MES a stop in the gap explains the level; with it, it does not (the forecasting benchmark:
    a swap 88 minutes into a gap the loom ran through, the old bobbin at 0.80 of a full package and drawing 0.87
    an hour, the new one read at 0.76). Only where the loss is at least ``ABOVE_OLD_MIN_FULL`` of a package:
    over a patrol's usual minutes it is a few sigma of the level, and plain noise above the falling level rose
    over the line (seed 6: 18 -> 33 false changes). Above by ``CHANGE_SIGMA`` and ``CHANGE_MIN_MM`` of radius
    too, as a rise must be."""
    assert f.t is not None
    loss = min(-(1.0 - RAN_OUT_RATE_REL) * v * _running_h(f, t), max(f.s, 0.0))
    if loss < ABOVE_OLD_MIN_FULL * full:
        return False
    slow = max(f.s - loss, 0.0)
    radius_above = math.sqrt(max(z, 0.0) + core**2) - math.sqrt(slow + core**2)
    return (z - slow > max(0.5 * loss, CHANGE_SIGMA * math.sqrt(f.p_ss + var_z))
            and radius_above > CHANGE_MIN_MM)


def _confirms(pending: tuple[str, float, float], z: float, var_z: float) -> bool:
    """A second rise (the caller checked it is one) confirms the first unless it is above it: after a swap the
    level only falls. (Not "about the same level": a fast loom draws much between two patrol visits.)"""
    _, pz, pvar = pending
    return z <= pz + CHANGE_SIGMA * math.sqrt(pvar + var_z)


def _fold(f: Filter, t: datetime, z: float, var_z: float, spec: BobbinSpec) -> Update:
    """A reading that is not a change: running (Kalman), standing (level only) or an outlier; an accepted one
    is remembered among the series' recent readings."""
    u = _fold_level(f, t, z, var_z, spec)
    if not u.accepted:
        return u
    remembered = replace(u.filter, recent=(*u.filter.recent, (t.isoformat(), z, var_z))[-RECENT_READINGS:])
    return Update(remembered, u.accepted, u.event, u.change)


def _fold_level(f: Filter, t: datetime, z: float, var_z: float, spec: BobbinSpec) -> Update:
    assert f.t is not None
    wall_dt = max((t - f.t).total_seconds() / 3600.0, 0.0)
    dt = _running_h(f, t)
    f = replace(f, hold_h=0.0)
    assert f.t is not None
    known = f.learned >= 2 and f.v < 0 and math.sqrt(f.p_vv) < RATE_KNOWN_REL * -f.v
    expected = -f.v * dt  # what the loom would have drawn, running
    drawn = f.s - z
    noise = math.sqrt(f.p_ss + var_z + (dt * dt) * f.p_vv)
    stood_all = f.machine_stood_since is not None and f.machine_stood_since <= f.t
    if f.s + f.v * dt <= 3.0 * math.sqrt(var_z):
        # The package is empty, or ran empty in the interval: nothing more to draw. The level follows the
        # readings and the rate is kept (it is the loom's, for the next bobbin), never learned from a bare core.
        level_var = f.p_ss + LEVEL_NOISE_MM2_SQ_PER_H * dt
        k = level_var / (level_var + var_z) if f.s <= 3.0 * math.sqrt(var_z) else 1.0
        new = replace(f, t=t, s=f.s + k * (z - f.s), p_ss=max((1 - k) * level_var, 1e-6), p_sv=0.0,
                      readings=f.readings + 1, rejected=(), seen_h=f.seen_h + wall_dt)
        return Update(new, True, "accepted")
    # A new bobbin whose readings are flat before the series has seen it run: its loom stands (its last rate
    # says how much it would have drawn), rather than runs at a rate near zero. (Left to the Kalman gain, the
    # flat readings taught the new series a rate of zero, and no forecast for hours.)
    young = (f.learned < 2 and f.last_rate is not None and f.last_rate < 0
             and -f.last_rate * dt > STOP_SIGMA * math.sqrt(min(f.p_ss, var_z) + var_z)
             and drawn < STOOD_FRACTION * -f.last_rate * dt)
    if young:
        expected = -f.last_rate * dt  # type: ignore[operator]
    if stood_all or young or (known and expected > STOP_SIGMA * noise and drawn < expected - STOP_SIGMA * noise):
        # The loom stood for (part of) the interval: the level follows the reading, the rate is kept.
        share = 0.0 if stood_all else min(max(drawn / expected, 0.0), 1.0)
        level_var = f.p_ss + LEVEL_NOISE_MM2_SQ_PER_H * dt
        if share < 0.15:  # stood throughout: average the flat readings
            k = level_var / (level_var + var_z)
            s_new, p_ss = f.s + k * (z - f.s), (1 - k) * level_var
        else:  # ran for a part: the level is where the reading is
            s_new, p_ss = z, var_z
        stood = f.stood_since or (f.t + timedelta(hours=share * dt) if share < STOOD_FRACTION else None)
        new = replace(f, t=t, s=s_new, p_ss=p_ss, p_sv=0.0, readings=f.readings + 1, rejected=(),
                      stood_since=stood, seen_h=f.seen_h + wall_dt, down_h=f.down_h + wall_dt - share * dt,
                      stops=f.stops + int(f.stood_since is None))
        return Update(new, True, "stood")
    s, v, p_ss, p_sv, p_vv = _predict(f, f.t + timedelta(hours=dt))
    innov_var = p_ss + var_z
    innov = z - s
    sigma = math.sqrt(innov_var)
    # Too fast to be yarn drawn: an outlier. Not in a series' first readings: its rate is still a guess (a
    # new bobbin's prior is the loom's last rate, which may be wrong), and a fast loom looks like outliers.
    if (innov < -OUTLIER_SIGMA * sigma and f.readings >= MIN_READINGS) or (
            f.readings < MIN_READINGS and _below_the_loom_s_rate(f, z, var_z, dt)):
        if f.rejected and z <= f.rejected[-1][1] + 3.0 * max(f.rejected[-1][2], math.sqrt(var_z)) and \
                _drawable(f.rejected[-1], t, z, var_z, spec):
            # Two readings in a row far below the prediction, the second not above the first: not two
            # outliers (1 % of readings each) but a model that is behind (a loom faster than it thought). The
            # level moves to the reading and the rate is opened up to be learned again; the count of outliers
            # gives back the one it took.
            _, prev_z, _ = f.rejected[-1]
            prev_t = datetime.fromisoformat(f.rejected[-1][0])
            pair_h = max((t - prev_t).total_seconds() / 3600.0, 1e-3)
            v_new = min(f.v, (z - prev_z) / pair_h) if z < prev_z else f.v
            new = replace(f, t=t, s=z, v=v_new, p_ss=var_z, p_sv=0.0,
                          p_vv=max(f.p_vv, (PRIOR_RATE_REL_SIGMA * v_new) ** 2), rejected=(),
                          readings=f.readings + 1, outliers=max(f.outliers - 1, 0), seen_h=f.seen_h + wall_dt)
            return Update(new, True, "restart")
        rejected = (*f.rejected[-2:], (t.isoformat(), z, math.sqrt(var_z)))
        return Update(replace(f, rejected=rejected, outliers=f.outliers + 1), False, "outlier")
    k_s, k_v = p_ss / innov_var, p_sv / innov_var
    new = replace(
        f, t=t, s=s + k_s * innov, v=v + k_v * innov,
        p_ss=(1 - k_s) * p_ss, p_sv=(1 - k_s) * p_sv, p_vv=p_vv - k_v * p_sv,
        readings=f.readings + 1, rejected=(), stood_since=None, seen_h=f.seen_h + wall_dt, learned=f.learned + 1,
    )
    return Update(new, True)


def _drawable(before: tuple[str, float, float], t: datetime, z: float, var_z: float, spec: BobbinSpec) -> bool:
    """Whether any loom can draw a package from the rejected reading ``before`` (iso time, z, sigma_z) down to
    ``z`` by ``t``: at most a full package in ``FASTEST_PACKAGE_H``, within 3 sigma of the two readings. A second
    reading far below the first is not a model behind the loom but another outlier (the forecasting benchmark,
    seed 7: a reading rejected after a stop, then a gross outlier 9 mm low 3 minutes later; the restart at it
    taught the series 17 times the loom's rate, and the next plain reading was a false change)."""
    at, before_z, before_sigma = before
    dt = max((t - datetime.fromisoformat(at)).total_seconds() / 3600.0, 0.0)
    full = max(spec.full_radius_mm**2 - spec.core_radius_mm**2, 1.0)
    return before_z - z <= full / FASTEST_PACKAGE_H * dt + 3.0 * math.sqrt(before_sigma**2 + var_z)


def _below_the_loom_s_rate(f: Filter, z: float, var_z: float, dt: float) -> bool:
    """In a series' first readings (no outlier is rejected there: its own rate is still a guess), a reading is
    still an outlier where the loom's last rate, known within ``RAN_OUT_RATE_REL``, cannot have drawn the
    package so far even at its fast end: the same loom draws the same yarn at the same mm^2/h. (A downward
    gross outlier as a new bobbin's second reading otherwise became its level and taught it five times the
    loom's rate: the forecasting benchmark, seeds 5-7, most of the false changes left after ``_above_recent``.)"""
    if not (f.last_rate_known and f.last_rate is not None and f.last_rate < 0):
        return False
    fastest = f.s + (1.0 + RAN_OUT_RATE_REL) * f.last_rate * dt
    return z < fastest - OUTLIER_SIGMA * math.sqrt(f.p_ss + var_z)


def replaced(f: Filter, at: datetime) -> Filter:
    """An operator recorded a bobbin change: the next reading starts a new series."""
    return Filter(last_rate=_running_rate(f), changes=f.changes + 1, outliers=f.outliers, series_start=at,
                  seen_h=f.seen_h, down_h=f.down_h, stops=f.stops, machine_stood_since=f.machine_stood_since,
                  mes_seen=f.mes_seen, last_rate_known=_running_rate_known(f), core_sum_mm=f.core_sum_mm,
                  cores=f.cores)


def machine_state(f: Filter, running: bool, since: datetime) -> Filter:
    """The MES says the loom runs (or stands) since ``since``. A stand holds the forecast still; when the loom
    runs again, the hours it stood after the last reading are skipped by the running prediction."""
    f = replace(f, mes_seen=True)
    if not running:
        if f.machine_stood_since is not None and f.machine_stood_since <= since:
            return f  # already standing since earlier
        return replace(f, machine_stood_since=since)
    if f.machine_stood_since is None:
        return f
    start = f.machine_stood_since if f.t is None else max(f.machine_stood_since, f.t)
    held = max((since - start).total_seconds() / 3600.0, 0.0)
    return replace(f, machine_stood_since=None, hold_h=f.hold_h + held)


@dataclass(frozen=True)
class Forecast:
    state: PredictionState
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
    # Where the run-out line starts: the time and s (mm^2) the crossings are counted from (the last reading,
    # after the hours the loom stood; or now, for a loom standing now). None without a rate.
    line_from: tuple[datetime, float] | None = None
    tube_mm: float | None = None  # the spindle's tube where its readings have measured it (``tube_mm``), else None


def downtime_share(f: Filter) -> float:
    """The share of time this spindle's loom stands, as seen so far (shrunk towards the prior)."""
    return (f.down_h + PRIOR_DOWN_FRACTION * PRIOR_DOWN_H) / (f.seen_h + PRIOR_DOWN_H)


def _crossing(f: Filter, rate: float, s_level: float, start: datetime, s_start: float, var_s: float,
              var_v: float) -> tuple[datetime, tuple[datetime, datetime]]:
    """When s falls from ``s_start`` (at ``start``) to ``s_level`` at the running ``rate``: the point if the
    loom keeps running (the MES's question: when does it run out if nothing stops it), and a 95 % interval
    that allows for its stops: from no stop at all (minus the rate's and level's uncertainty, delta method)
    to the running time stretched by the spindle's downtime share plus the stops' spread."""
    running_h = min(max(s_start - s_level, 0.0) / -rate, MAX_HORIZON_H)
    a, b = 1.0 / -rate, (s_start - s_level) / (rate * rate)
    var_v = var_v + (RATE_FLOOR_REL * rate) ** 2  # the loom's speed changes without notice (a few %)
    sd = math.sqrt(max(a * a * var_s + b * b * var_v, 0.0))
    down = min(downtime_share(f), 0.9)
    stop_h = (f.down_h + PRIOR_STOP_H * PRIOR_STOPS) / (f.stops + PRIOR_STOPS)  # a stop's mean length
    wall_h = running_h / (1 - down)
    var_stops = 2.0 * running_h * stop_h * down / (1 - down)  # compound Poisson, exponential lengths
    lo_h = max(running_h - Z95 * sd, 0.0)
    # The stops' spread is heavy-tailed (a maintenance stop of hours among breaks of minutes): its normal
    # approximation is widened by STOPS_TAIL.
    hi_h = wall_h + Z95 * math.sqrt(sd * sd + STOPS_TAIL**2 * var_stops)
    cap = timedelta(hours=MAX_HORIZON_H)
    return (start + min(timedelta(hours=running_h), cap),
            (start + min(timedelta(hours=lo_h), cap), start + min(timedelta(hours=hi_h), cap)))


def forecast(f: Filter, spec: BobbinSpec, now: datetime) -> Forecast:
    """What the model says at time ``now``. ``predicted empty`` is when the yarn runs out (s = 0, the radius
    at the core); statuses and the schedule's safety lead take care of "before". A standing loom's spindle
    gets the run-out if it restarts now (state ``stopped``); the MES's word that it stands (``machine_state``)
    holds the forecast still from then."""
    core = tube_mm(f, spec)
    tube = core if f.cores else None
    if f.t is None:
        return Forecast(PredictionState.INSUFFICIENT_DATA, None, None, None, None, None, None, None, None, 0, f.changes,
                        f.outliers, tube_mm=tube)
    radius = math.sqrt(max(f.s, 0.0) + core**2)
    rate = f.v if f.learned >= 1 and f.v < 0 and math.sqrt(f.p_vv) < RATE_KNOWN_REL * -f.v else None
    if rate is None and f.last_rate is not None and f.last_rate < 0 and f.learned < 2:
        rate = f.last_rate  # a new bobbin not yet seen running: the loom's last rate
    stood = f.machine_stood_since if f.machine_stood_since is not None else f.stood_since
    state: PredictionState
    if rate is None:
        state = PredictionState.INSUFFICIENT_DATA
    elif stood is not None:
        state = PredictionState.STOPPED
    elif f.changes and f.series_start is not None and (now - f.series_start).total_seconds() / 3600 < NEW_BOBBIN_H:
        state = PredictionState.NEW_BOBBIN
    else:
        state = PredictionState.CONSUMING
    g_per_h = None if rate is None else -rate * math.pi * spec.package_height_mm * spec.density_g_cm3 / 1000.0
    m_per_min = None if g_per_h is None else g_per_h / spec.tex * 1000.0 / 60.0
    empty_at = interval = low_at = crit_at = None
    line_from = None
    if rate is not None:
        var_v = f.p_vv if rate == f.v else (PRIOR_FORECAST_REL_SIGMA * rate) ** 2
        if stood is not None:  # the run-out if the loom restarts now: what it drew before it stood, then hold
            ran_h = max((stood - f.t).total_seconds() / 3600, 0.0)
            start, s_start, var_s = max(now, f.t), f.s + rate * ran_h, f.p_ss
        else:  # from the last reading, skipping the hours the MES says the loom stood since
            start, s_start, var_s = f.t + timedelta(hours=f.hold_h), f.s, f.p_ss
        full = spec.full_radius_mm**2 - core**2
        empty_at, interval = _crossing(f, rate, 0.0, start, s_start, var_s, var_v)
        low_at = _crossing(f, rate, full * spec.low_pct / 100.0, start, s_start, var_s, var_v)[0]
        crit_at = _crossing(f, rate, full * spec.critical_pct / 100.0, start, s_start, var_s, var_v)[0]
        line_from = (start, s_start)
    return Forecast(state, radius - core, rate, g_per_h, m_per_min, empty_at, interval, low_at, crit_at,
                    f.readings, f.changes, f.outliers, line_from=line_from, tube_mm=tube)


def to_json(f: Filter) -> dict[str, object]:
    """The filter as JSON-able data (for the store)."""
    return {
        "t": f.t.isoformat() if f.t else None, "s": f.s, "v": f.v, "p_ss": f.p_ss, "p_sv": f.p_sv, "p_vv": f.p_vv,
        "readings": f.readings, "series_start": f.series_start.isoformat() if f.series_start else None,
        "last_rate": f.last_rate, "rejected": [list(r) for r in f.rejected], "changes": f.changes,
        "outliers": f.outliers, "pending": list(f.pending) if f.pending else None,
        "stood_since": f.stood_since.isoformat() if f.stood_since else None, "seen_h": f.seen_h,
        "down_h": f.down_h, "stops": f.stops,
        "machine_stood_since": f.machine_stood_since.isoformat() if f.machine_stood_since else None,
        "hold_h": f.hold_h, "learned": f.learned, "mes_seen": f.mes_seen, "last_rate_known": f.last_rate_known,
        "recent": [list(r) for r in f.recent], "core_sum_mm": f.core_sum_mm, "cores": f.cores,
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

    def optional(key: str) -> float:
        value = data.get(key)
        return float(value) if isinstance(value, int | float) else 0.0

    rejected_raw = data.get("rejected") or []
    assert isinstance(rejected_raw, list)
    last_rate = data.get("last_rate")
    pending = data.get("pending")
    return Filter(
        t=when("t"), s=num("s"), v=num("v"), p_ss=num("p_ss"), p_sv=num("p_sv"), p_vv=num("p_vv"),
        readings=int(num("readings")), series_start=when("series_start"),
        last_rate=float(last_rate) if isinstance(last_rate, int | float) else None,
        rejected=tuple((str(a), float(b), float(c)) for a, b, c in rejected_raw),
        changes=int(num("changes")), outliers=int(num("outliers")),
        # Added in issue 12; a state stored before has none of them.
        pending=(str(pending[0]), float(pending[1]), float(pending[2])) if isinstance(pending, list) else None,
        stood_since=when("stood_since"), seen_h=optional("seen_h"), down_h=optional("down_h"),
        stops=int(optional("stops")), machine_stood_since=when("machine_stood_since"), hold_h=optional("hold_h"),
        learned=int(optional("learned")) if "learned" in data else int(num("readings")),
        mes_seen=bool(data.get("mes_seen", False)), last_rate_known=bool(data.get("last_rate_known", False)),
        recent=_triples(data.get("recent")), core_sum_mm=optional("core_sum_mm"), cores=int(optional("cores")),
    )


def _triples(value: object) -> tuple[tuple[str, float, float], ...]:
    """A stored list of [iso time, z, var_z] (none in a state stored before they were kept)."""
    if not isinstance(value, list):
        return ()
    return tuple((str(p[0]), float(p[1]), float(p[2])) for p in value if isinstance(p, list) and len(p) == 3)
