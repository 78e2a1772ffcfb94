"""Forecast accuracy, change detection and update cost on many simulated spindle histories.

    .venv/bin/python -m bench.forecast [--spindles 2000] [--seed 5]

Each history: a loom that empties a full package in 4-16 h, a 5-minute patrol with jitter, reading noise
0.03-0.1 mm, 1 % gross outliers and 2 % readings flagged by the measurement core, a stop of 0.5-2 h in
a third of histories, a speed change in another third, and a bobbin change at run-out. Reports the median and
90th percentile of |predicted - true run-out| / true remaining time by history length (time since the
series began), change-detection misses and false alarms per 1,000 readings, and the cost of one update.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from datetime import UTC, datetime

import numpy as np

from app.forecast import Filter, forecast, observe
from app.simulate import Segment, SpindleTruth, readings
from app.yarn import BobbinSpec

SPEC = BobbinSpec(core_radius_mm=19, full_radius_mm=110, package_height_mm=150, tex=20, density_g_cm3=0.45,
                  low_pct=25, critical_pct=10)
FULL = SPEC.full_radius_mm**2 - SPEC.core_radius_mm**2
T0 = datetime(2026, 1, 1, tzinfo=UTC)
LENGTHS_MIN = (10, 20, 30, 60, 120, 240)


def history(rng: np.random.Generator) -> tuple[SpindleTruth, np.ndarray, float, str]:
    life_h = rng.uniform(4, 16)
    rate = -FULL / life_h
    segments = [Segment(0.0, rate)]
    kind = "constant"
    if rng.random() < 1 / 3:  # a stop
        start = rng.uniform(0.5, life_h * 0.6)
        segments += [Segment(start, 0.0), Segment(start + rng.uniform(0.5, 2.0), rate)]
        kind = "stop"
    elif rng.random() < 0.5:  # a speed change
        segments.append(Segment(rng.uniform(0.5, life_h * 0.6), rate * rng.uniform(0.6, 1.5)))
        kind = "speed_change"
    truth = SpindleTruth(SPEC, T0, segments)
    empty = truth.empty_after(0.0, limit_h=60) or 60.0
    truth.changes_h = [empty + rng.uniform(0.05, 0.5)]
    end = truth.changes_h[0] + 3.0
    times = np.cumsum(rng.uniform(4, 6, int(end * 60 / 4)) / 60)
    # Reading noise at the measurement core's reported uncertainty (0.03-0.05 mm on renders), up to twice
    # that for a workshop's worse views.
    return truth, times[times < end], float(rng.uniform(0.03, 0.1)), kind


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--spindles", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    errors: dict[int, list[float]] = {m: [] for m in LENGTHS_MIN}
    by_kind: dict[str, dict[int, list[float]]] = {k: {m: [] for m in LENGTHS_MIN}
                                                  for k in ("constant", "stop", "speed_change")}
    readings_total = misses = false_alarms = changes_total = 0
    update_s, updates = 0.0, 0
    for _ in range(args.spindles):
        truth, times, sigma, kind = history(rng)
        rs = readings(truth, times, sigma, rng, outlier_rate=0.01, flagged_rate=0.02)
        change_h = truth.changes_h[0]
        f = Filter()
        detected_at: list[float] = []
        done = set()
        for r in rs:
            t0 = time.perf_counter()
            u = observe(f, r, SPEC)
            update_s += time.perf_counter() - t0
            updates += 1
            f = u.filter
            h = (r.measured_at - T0).total_seconds() / 3600
            if u.event == "bobbin_change":
                detected_at.append(h)
            # Forecast quality on the first package, by history length.
            for m in LENGTHS_MIN:
                if m not in done and h >= m / 60 and h < change_h:
                    done.add(m)
                    true_empty = truth.empty_after(h)
                    fc = forecast(f, SPEC, r.measured_at)
                    if true_empty is None or true_empty - h < 0.25:
                        continue
                    if fc.empty_at is None:
                        err = 1.0  # no forecast (too little data, or stopped) counts as 100 % wrong
                    else:
                        pred = (fc.empty_at - T0).total_seconds() / 3600
                        err = abs(pred - true_empty) / (true_empty - h)
                    errors[m].append(err)
                    by_kind[kind][m].append(err)
        readings_total += len(rs)
        changes_total += 1
        hits = [d for d in detected_at if change_h <= d <= change_h + 0.25]
        misses += int(not hits)
        false_alarms += len(detected_at) - min(len(hits), 1)
    def stats(groups: dict[int, list[float]]) -> dict[int, dict[str, float | int | None]]:
        return {m: {"n": len(v), "median": float(np.median(v)) if v else None,
                    "p90": float(np.percentile(v, 90)) if v else None} for m, v in groups.items()}

    table = stats(errors)
    summary = {
        "date": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()}, Python {platform.python_version()}",
        "spindles": args.spindles, "readings": readings_total, "relative_runout_error_by_history_min": table,
        "by_kind": {k: stats(v) for k, v in by_kind.items()},
        "changes": changes_total, "missed_changes": misses, "false_changes": false_alarms,
        "false_changes_per_1000_readings": 1000 * false_alarms / readings_total,
        "update_us": 1e6 * update_s / updates,
    }
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
