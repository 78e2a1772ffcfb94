"""Patrol histories as a real shop gives them (issue 12): looms that stop, irregular patrols with charging
gaps, bobbins swapped early or left empty, noisy and flagged readings. Pure; with known truth. Used by the
forecasting benchmark (its default scenario) and tests; the gentle world of ``app.simulation.histories`` is
one scenario among others.

The depletion law is the project's one (``app.core.forecast``'s physics, the same in
``app.simulation.histories`` and the simulated camera): a running loom draws yarn at a linear speed, so
``s = R^2 - r_core^2`` falls linearly while it runs (here at a per-spindle rate times the loom's speed
factor) and stays flat while it stands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import datetime, timedelta

import numpy as np

from app.core.forecast import Reading
from app.core.vocabulary import Flag
from app.core.yarn import BobbinSpec, radius_left_mm

SHIFT_HOURS = (6.0, 14.0, 22.0)


@dataclass(frozen=True)
class Stop:
    start_h: float
    end_h: float
    kind: str  # break | knot | maintenance | shift | empty


@dataclass
class Loom:
    """When the loom runs, and at what relative speed (piecewise constant)."""

    stops: list[Stop]
    speed_changes: list[tuple[float, float]]  # (from hour, factor)

    def speed(self, h: float) -> float:
        factor = 1.0
        for start, f in self.speed_changes:
            if start <= h:
                factor = f
        return factor

    def stop_between(self, a: float, b: float) -> bool:
        return any(s.start_h < b and s.end_h > a for s in self.stops if s.kind != "empty")


@dataclass
class Bobbin:
    on_h: float  # put on the spindle
    off_h: float  # taken off (math.inf: still on at the end)
    start_s: float  # s when put on (full, or partly used for the first bobbin of the data)
    out_h: float | None = None  # ran out (s reached 0) at, if before it was taken off


@dataclass
class SpindleHistory:
    spec: BobbinSpec
    t0: datetime
    hours: float
    base_rate: float  # mm^2/h while running at factor 1 (negative)
    sigma_mm: float
    loom: Loom
    bobbins: list[Bobbin] = field(default_factory=list)
    readings: list[Reading] = field(default_factory=list)
    reading_h: list[float] = field(default_factory=list)

    _cum: np.ndarray | None = None  # s drawn by the loom up to each minute (mm^2), rebuilt on change

    GRID_PER_H = 60
    EXTEND_H = 24 * 10.0  # beyond the data the loom runs on at its last speed, with no stops

    def rebuild(self) -> None:
        n = int((self.hours + self.EXTEND_H) * self.GRID_PER_H) + 2
        running = np.ones(n)
        for st in self.loom.stops:
            a, b = math.ceil(st.start_h * self.GRID_PER_H), math.ceil(st.end_h * self.GRID_PER_H)
            running[max(a, 0):max(b, 0)] = 0.0
        speed = np.ones(n)
        for start, f in self.loom.speed_changes:
            speed[int(start * self.GRID_PER_H):] = f
        self._cum = np.concatenate([[0.0], np.cumsum(running * speed * (-self.base_rate) / self.GRID_PER_H)])

    def consumed_until(self, h: float) -> float:
        assert self._cum is not None
        x = h * self.GRID_PER_H
        i = int(min(max(x, 0), len(self._cum) - 2))
        return float(self._cum[i] + (self._cum[i + 1] - self._cum[i]) * (x - i))

    def bobbin_at(self, h: float) -> Bobbin | None:
        for b in self.bobbins:
            if b.on_h <= h < b.off_h:
                return b
        return None

    def s_at(self, h: float) -> float:
        b = self.bobbin_at(h)
        if b is None:
            return 0.0
        return max(b.start_s - (self.consumed_until(h) - self.consumed_until(b.on_h)), 0.0)

    def runout_after(self, h: float) -> float | None:
        """When the bobbin on at ``h`` runs out (s reaches 0), were it left on: the truth a forecast at ``h``
        is judged against (for a bobbin swapped early, the time it would have run out)."""
        b = self.bobbin_at(h)
        if b is None:
            return None
        assert self._cum is not None
        target = self.consumed_until(b.on_h) + b.start_s
        i = int(np.searchsorted(self._cum, target))
        return None if i >= len(self._cum) else i / self.GRID_PER_H


def _loom(rng: np.random.Generator, hours: float) -> Loom:
    stops: list[Stop] = []
    t = float(rng.exponential(1 / 0.3))
    while t < hours:
        kind = rng.choice(["break", "knot", "maintenance"], p=[0.75, 0.18, 0.07])
        if kind == "break":
            dur = float(np.clip(rng.lognormal(math.log(6.0), 0.8), 1.0, 40.0)) / 60.0
        elif kind == "knot":
            dur = float(rng.uniform(20, 120)) / 60.0
        else:
            dur = float(rng.uniform(1.0, 5.0))
        stops.append(Stop(t, t + dur, str(kind)))
        t += dur + float(rng.exponential(1 / 0.3))
    for day in range(int(hours // 24) + 1):  # shift changes at fixed hours, some days
        if rng.random() < 0.5:
            for sh in SHIFT_HOURS:
                start = day * 24 + sh
                if start < hours:
                    stops.append(Stop(start, start + float(rng.uniform(10, 30)) / 60.0, "shift"))
    speed: list[tuple[float, float]] = []
    t = float(rng.exponential(10.0))
    while t < hours:
        speed.append((t, float(rng.uniform(0.92, 1.08))))
        t += float(rng.exponential(10.0))
    return Loom(sorted(stops, key=lambda s: s.start_h), speed)


def _patrol_times(rng: np.random.Generator, hours: float) -> list[float]:
    """Irregular visits every 2-15 min; the robot charges 40-75 min every 5-9 h (no readings)."""
    charges: list[tuple[float, float]] = []
    t = float(rng.uniform(0, 9))
    while t < hours:
        dur = float(rng.uniform(40, 75)) / 60
        charges.append((t, t + dur))
        t += dur + float(rng.uniform(5, 9))
    out, t = [], float(rng.uniform(0, 0.25))
    while t < hours:
        if not any(a <= t < b for a, b in charges):
            out.append(t)
        t += float(rng.uniform(2, 15)) / 60
    return out


def history(rng: np.random.Generator, spec: BobbinSpec, t0: datetime, hours: float = 48.0) -> SpindleHistory:
    """One spindle's realistic history (issue 12's conditions)."""
    full = spec.full_radius_mm**2 - spec.core_radius_mm**2
    life_h = float(math.exp(rng.uniform(math.log(0.75), math.log(30.0))))  # a full package, running
    sigma = float(rng.uniform(0.05, 0.5))
    h = SpindleHistory(spec, t0, hours, -full / life_h, sigma, _loom(rng, hours))
    h.rebuild()
    # Bobbins: the first partly used; a third swapped early with minutes left, the rest run out and stand
    # empty 0.5-240 min (the loom stands with them) before a new one goes on.
    on, s0 = 0.0, float(rng.uniform(0.1, 1.0)) * full
    while on < hours:
        b = Bobbin(on, math.inf, s0)
        h.bobbins.append(b)
        out = h.runout_after(on)
        if out is None or out >= hours:
            break
        if rng.random() < 1 / 3:
            left_min = float(rng.uniform(2, 20))
            off = max(on + 0.05, out - left_min / 60 / max(h.loom.speed(out), 0.5))
        else:
            b.out_h = out
            empty = float(rng.uniform(0.5, 240)) / 60
            h.loom.stops.append(Stop(out, out + empty, "empty"))
            h.loom.stops.sort(key=lambda s: s.start_h)
            h.rebuild()
            off = out + empty
        b.off_h = off
        on, s0 = off + 1.0 / 60, full
    _read(h, rng)
    return h


FLAG_LOW, FLAG_OCCLUDED = Flag.LOW_MATCH_SCORE, Flag.PARTIAL_OCCLUSION


def _read(h: SpindleHistory, rng: np.random.Generator) -> None:
    core = h.spec.core_radius_mm
    for t in _patrol_times(rng, h.hours):
        if h.bobbin_at(t) is None:
            continue  # between taking one off and putting the next on
        radius = radius_left_mm(core, h.s_at(t), 0.0)
        noise, flags = h.sigma_mm, []
        u = rng.random()
        if u < 0.05:
            noise, flags = 2.5 * h.sigma_mm, [FLAG_LOW]
        elif u < 0.06:
            noise, flags = 2.5 * h.sigma_mm, [FLAG_OCCLUDED]
        measured = radius + float(rng.normal(0.0, noise))
        if rng.random() < 0.01:  # a gross outlier, flagged 30 % of the time
            measured += float(rng.choice([-1, 1]) * rng.uniform(2, 20))
            if rng.random() < 0.3 and not flags:
                flags = [FLAG_LOW]
        core_measured = core + float(rng.normal(0, 0.1)) if rng.random() < 0.15 else None
        h.readings.append(Reading(h.t0 + timedelta(hours=t), max(measured, 1.0), h.sigma_mm, core_measured,
                                  tuple(flags)))
        h.reading_h.append(t)


def changes_h(h: SpindleHistory) -> list[float]:
    """When each bobbin after the first was put on."""
    return [b.on_h for b in h.bobbins[1:]]


def spec_for(rng: np.random.Generator) -> BobbinSpec:
    """A bobbin type: tex 10-60, density 0.35-0.55 g/cm^3."""
    return BobbinSpec(core_radius_mm=19.0, full_radius_mm=float(rng.uniform(80, 120)), package_height_mm=150.0,
                      tex=float(rng.uniform(10, 60)), density_g_cm3=float(rng.uniform(0.35, 0.55)),
                      low_pct=25.0, critical_pct=10.0)


