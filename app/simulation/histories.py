"""Simulated spindle histories with known truth: how a package empties while its loom runs, stops, changes
speed and gets a new bobbin. Pure; used by the forecasting tests and benchmark (and the simulated camera).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import datetime, timedelta

import numpy as np

from app.core.forecast import Reading
from app.core.vocabulary import Flag
from app.core.yarn import BobbinSpec, radius_left_mm


@dataclass(frozen=True)
class Segment:
    """From ``start_h`` on, the loom draws ``rate`` mm^2/h of s = R^2 - r^2 (0 = stopped)."""

    start_h: float
    rate: float


@dataclass
class SpindleTruth:
    spec: BobbinSpec
    t0: datetime
    segments: list[Segment]
    changes_h: list[float] = field(default_factory=list)  # bobbin changes (a full package again)
    start_s: float | None = None

    def s_at(self, hours: float) -> float:
        """True s at ``hours`` after t0 (never below zero: an empty package stays empty)."""
        full = self.spec.full_radius_mm**2 - self.spec.core_radius_mm**2
        start = 0.0
        s = self.start_s if self.start_s is not None else full
        for change in sorted(self.changes_h):
            if change <= hours:
                s, start = full, change
        # integrate the piecewise-constant rate from `start` to `hours`
        edges = [seg.start_h for seg in self.segments] + [math.inf]
        for seg, end in zip(self.segments, edges[1:], strict=True):
            a, b = max(seg.start_h, start), min(end, hours)
            if b > a:
                s += seg.rate * (b - a)
        return max(s, 0.0)

    def radius_at(self, hours: float) -> float:
        return radius_left_mm(self.spec.core_radius_mm, self.s_at(hours), 0.0)

    def empty_after(self, hours: float, limit_h: float = 24 * 30) -> float | None:
        """True time (hours after t0) when the yarn runs out (s = 0, the radius at the core) after ``hours``,
        if it does before the next bobbin change."""
        empty_s = 0.0
        next_change = min([c for c in self.changes_h if c > hours], default=math.inf)
        t, step = hours, 1.0 / 60
        while t < min(limit_h, next_change):
            if self.s_at(t) <= empty_s:
                return t
            t += step
        return None


def readings(truth: SpindleTruth, times_h: np.ndarray, sigma_mm: float, rng: np.random.Generator,
             outlier_rate: float = 0.0, flagged_rate: float = 0.0) -> list[Reading]:
    """Noisy readings at ``times_h``; some gross outliers (a misdetection) and some flagged readings."""
    out = []
    for t in times_h:
        radius = truth.radius_at(float(t)) + rng.normal(0.0, sigma_mm)
        flags: tuple[str, ...] = ()
        if rng.random() < outlier_rate:
            radius -= rng.uniform(5, 30)  # a neighbour's silhouette, a hand in front: far too small
        if rng.random() < flagged_rate:
            radius += rng.normal(0, 10)
            flags = (Flag.LEFT_RIGHT_DISAGREE,)
        out.append(Reading(truth.t0 + timedelta(hours=float(t)), max(radius, 1.0), sigma_mm,
                           truth.spec.core_radius_mm, flags))
    return out
