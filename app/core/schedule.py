"""The replacement plan: which bobbins to change in the coming hours, grouped into visits, in walking
order. Pure: forecasts in, a plan out.

- A job is a spindle whose package runs out before ``now + horizon``; it is due ``safety_lead`` before
  its predicted run-out (the lower end of the interval where the model is unsure).
- Jobs on the same machine due within ``group_window`` of the machine's first job are one visit.
- Visits are listed in walking order: aisle rows in order, along each row in column order, turning at
  the row's end (row 1 upwards, row 2 downwards, ...), as an operator walks the shop.
- For each machine with a job: when it would stop if nothing is done (its first spindle's run-out).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime, timedelta


@dataclass(frozen=True)
class Due:
    spindle_id: str
    machine_id: str
    row: int
    column: int
    empty_at: datetime
    empty_low: datetime  # lower end of the run-out interval


@dataclass(frozen=True)
class Job:
    spindle_id: str
    empty_at: datetime
    due_at: datetime


@dataclass(frozen=True)
class Visit:
    machine_id: str
    row: int
    column: int
    due_at: datetime  # the earliest job's due time
    machine_stops_at: datetime
    jobs: list[Job] = field(default_factory=list)


def walking_key(row: int, column: int) -> tuple[int, int]:
    return (row, column if row % 2 == 1 else -column)


def plan(dues: list[Due], now: datetime, horizon: timedelta, safety_lead: timedelta,
         group_window: timedelta) -> list[Visit]:
    end = now + horizon
    by_machine: dict[str, list[Due]] = {}
    for d in dues:
        if d.empty_at <= end:
            by_machine.setdefault(d.machine_id, []).append(d)
    visits: list[Visit] = []
    for machine_id, items in by_machine.items():
        items.sort(key=lambda d: d.empty_low)
        jobs = [Job(d.spindle_id, d.empty_at, min(d.empty_low, d.empty_at) - safety_lead) for d in items]
        # One visit for what falls due close together; later jobs on the same machine make further visits.
        groups: list[list[Job]] = [[]]
        for job in jobs:
            if groups[-1] and job.due_at - groups[-1][0].due_at > group_window:
                groups.append([])
            groups[-1].append(job)
        stops = min(d.empty_at for d in items)
        for group in groups:
            visits.append(Visit(machine_id, items[0].row, items[0].column, max(group[0].due_at, now), stops,
                                group))
    visits.sort(key=lambda v: (walking_key(v.row, v.column), v.due_at))
    return visits


def next_visit(visits: list[Visit]) -> Visit | None:
    """The most urgent visit: the earliest due time."""
    return min(visits, key=lambda v: v.due_at) if visits else None
