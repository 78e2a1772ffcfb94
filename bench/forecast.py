"""Forecast accuracy, change detection and update cost on simulated spindle histories.

    .venv/bin/python -m bench.forecast [--scenario patrol|gentle] [--spindles 200] [--hours 48] [--seed 5]
                                       [--mes] [--configured-core-offset-mm D]

``patrol`` (the default, issue 12): the conditions of a real patrol (``app.simulation.patrol``): readings
every 2-15 min with charging gaps, loom stops (breaks, knots, maintenance, shift changes), speed changes,
bobbins swapped early or left empty, stated sigma 0.05-0.5 mm, flagged readings with more noise, 1 % gross
outliers, the core measured on 15 % of readings. ``gentle``: the earlier benchmark's world
(``app.simulation.histories``).

At every half hour of every spindle's history: is there a forecast while a bobbin is loaded; the relative
run-out error |predicted - true| / (true - now), where the truth is when the bobbin on the spindle would run
out (s = 0); whether the 95 % interval holds it. By the time the bobbin has been on (<15, 15-30, 30-60, >60
min) and with or without a stop ahead; "clean" instants: over an hour of history and no stop from an hour
before to the run-out. Bobbin changes: a swap detected at its first or second reading counts; later is a miss;
any other detection is a false change.

``--configured-core-offset-mm D``: the spindles are configured with a core D mm off the tube they hold (a bobbin
type's nominal core against the tube on the creel); the readings that measure their core measure the real one.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import time
from collections import defaultdict
from datetime import UTC, datetime, timedelta

import numpy as np

from app.core.forecast import CHANGE_MIN_MM, Filter, Reading, forecast, machine_state, observe
from app.simulation import patrol

T0 = datetime(2026, 1, 1, tzinfo=UTC)
BUCKETS = ((0, 15, "<15"), (15, 30, "15-30"), (30, 60, "30-60"), (60, 10**9, ">60"))


def _bucket(minutes: float) -> str:
    return next(name for lo, hi, name in BUCKETS if lo <= minutes < hi)


def evaluate(histories: list[patrol.SpindleHistory], mes: bool = False) -> dict[str, object]:
    """``mes``: the loom's state is known too (PUT /machines/{id}/state at every stop and restart)."""
    errors: dict[tuple[str, bool], list[float]] = defaultdict(list)
    clean: list[float] = []
    tally = [0, 0, 0, 0]  # instants: interval holds the truth, interval judged, bobbin loaded, forecast given
    readings_total = missed = late = false = swaps = unseen = no_rise = 0
    update_s, updates = 0.0, 0
    for h in histories:
        f = Filter()
        detections: list[int] = []
        instants = np.arange(0.5, h.hours + 1e-9, 0.5)
        k = 0
        marks = sorted([(st.start_h, False) for st in h.loom.stops] + [(st.end_h, True) for st in h.loom.stops])
        m = 0
        for i, r in enumerate(h.readings):
            while mes and m < len(marks) and marks[m][0] < h.reading_h[i]:
                k = _judge_until(h, f, instants, k, marks[m][0], errors, clean, tally)
                f = machine_state(f, marks[m][1], T0 + timedelta(hours=marks[m][0]))
                m += 1
            k = _judge_until(h, f, instants, k, h.reading_h[i], errors, clean, tally)
            t = time.perf_counter()
            u = observe(f, r, h.spec)
            update_s += time.perf_counter() - t
            updates += 1
            f = u.filter
            if u.event == "bobbin_change":
                detections.append(i)
        readings_total += len(h.readings)
        used: set[int] = set()
        for on in patrol.changes_h(h):
            first = next((j for j, t in enumerate(h.reading_h) if t >= on), None)
            if first is None:
                continue
            if first == 0:
                continue  # swapped before the data's first reading: nothing to detect it against
            if h.s_at(h.reading_h[first]) <= 0:
                unseen += 1  # the new bobbin ran out before the patrol came by: no reading ever shows it
                continue
            swaps += 1
            hit = [d for d in detections if first <= d <= first + 1]
            if hit:
                used.add(hit[0])
            else:
                missed += 1
                late += int(any(first + 1 < d <= first + 6 for d in detections))
                # The new bobbin's first reading not CHANGE_MIN_MM above the old one's last: no rise shows the
                # swap (a fast loom drew the new bobbin below the old level while the robot was away).
                no_rise += int(h.readings[first].radius_mm < h.readings[first - 1].radius_mm + CHANGE_MIN_MM)
        false += len([d for d in detections if d not in used])

    def stats(values: list[float]) -> dict[str, float | int | None]:
        return {"n": len(values), "median": round(float(np.median(values)), 4) if values else None,
                "p90": round(float(np.percentile(values, 90)), 4) if values else None}

    table = {f"{name}, {'stop ahead' if stop else 'no stop ahead'}": stats(errors[(name, stop)])
             for _, _, name in BUCKETS for stop in (False, True)}
    overall = [e for v in errors.values() for e in v]
    return {
        "spindles": len(histories), "readings": readings_total,
        "forecast_at_loaded_instants": round(tally[3] / max(tally[2], 1), 4),
        "relative_runout_error": {"overall": stats(overall), "clean": stats(clean), **table},
        "coverage_95": round(tally[0] / max(tally[1], 1), 4),
        "swaps": swaps, "swaps_never_seen_loaded": unseen, "missed_changes": missed,
        "missed_but_detected_later": late, "missed_without_a_rise": no_rise, "false_changes": false,
        "false_changes_per_1000_readings": round(1000 * false / max(readings_total, 1), 3),
        "update_us": round(1e6 * update_s / max(updates, 1), 1),
    }


def _judge_until(h: patrol.SpindleHistory, f: Filter, instants: np.ndarray, k: int, at_h: float,
                 errors: dict[tuple[str, bool], list[float]], clean: list[float], tally: list[int]) -> int:
    """Judge the filter's forecast at every instant from ``instants[k]`` up to ``at_h``; the next index."""
    while k < len(instants) and instants[k] < at_h:
        _judge(h, f, float(instants[k]), errors, clean, tally)
        k += 1
    return k


def _judge(h: patrol.SpindleHistory, f: Filter, at_h: float, errors: dict[tuple[str, bool], list[float]],
           clean: list[float], counts: list[int]) -> None:
    """One instant: [covered, judged, loaded, forecast given] added to ``counts``."""
    b = h.bobbin_at(at_h)
    if b is None or h.s_at(at_h) <= 0:
        return
    counts[2] += 1
    now = T0 + timedelta(hours=at_h)
    fc = forecast(f, h.spec, now)
    truth = h.runout_after(at_h)
    if fc.empty_at is None:
        return
    counts[3] += 1
    if truth is None or truth - at_h < 5 / 60 or truth > h.hours + h.EXTEND_H - 1:
        return
    pred = (fc.empty_at - T0).total_seconds() / 3600
    err = abs(pred - truth) / (truth - at_h)
    history_min = 60 * (at_h - b.on_h)
    stop_ahead = h.loom.stop_between(at_h, truth)
    errors[(_bucket(history_min), stop_ahead)].append(err)
    if history_min > 60 and not h.loom.stop_between(at_h - 1, truth):
        clean.append(err)
    if fc.empty_interval is not None:
        counts[1] += 1
        lo, hi = ((x - T0).total_seconds() / 3600 for x in fc.empty_interval)
        counts[0] += int(lo <= truth <= hi)


def gentle(rng: np.random.Generator, spindles: int) -> list[patrol.SpindleHistory]:
    """The earlier benchmark's world, in the same form: no stops, 5-minute patrols, 0.03-0.1 mm noise."""
    out = []
    for _ in range(spindles):
        spec = patrol.spec_for(rng)
        full = spec.full_radius_mm**2 - spec.core_radius_mm**2
        h = patrol.SpindleHistory(spec, T0, 24.0, -full / float(rng.uniform(4, 16)), float(rng.uniform(0.03, 0.1)),
                                  patrol.Loom([], []))
        h.rebuild()
        h.bobbins.append(patrol.Bobbin(0.0, 24.0 + h.EXTEND_H, full))
        for t in np.cumsum(rng.uniform(4, 6, 24 * 12) / 60):
            if t < h.hours:
                radius = (h.s_at(float(t)) + spec.core_radius_mm**2) ** 0.5 + float(rng.normal(0, h.sigma_mm))
                h.readings.append(Reading(T0 + timedelta(hours=float(t)), radius, h.sigma_mm))
                h.reading_h.append(float(t))
        out.append(h)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", choices=["patrol", "gentle"], default="patrol")
    parser.add_argument("--spindles", type=int, default=200)
    parser.add_argument("--hours", type=float, default=48.0)
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--mes", action="store_true", help="the loom's state is known from the MES as well")
    parser.add_argument("--configured-core-offset-mm", type=float, default=0.0,
                        help="the spindles' configured core lies this far from the tube's (mm)")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    if args.scenario == "patrol":
        histories = [patrol.history(rng, patrol.spec_for(rng), T0, args.hours) for _ in range(args.spindles)]
    else:
        histories = gentle(rng, args.spindles)
    for h in histories:  # made with the true core; only what the forecaster is told changes
        h.spec = dataclasses.replace(h.spec, core_radius_mm=h.spec.core_radius_mm + args.configured_core_offset_mm)
    summary = {"date": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()}, Python "
               f"{platform.python_version()}", "scenario": args.scenario, "seed": args.seed, "mes": args.mes,
               "configured_core_offset_mm": args.configured_core_offset_mm,
               **evaluate(histories, args.mes)}
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
