"""The replacement plan: due times, grouping per machine, walking order (pure)."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

from app.core.schedule import Due, next_visit, plan, walking_key

NOW = datetime(2026, 12, 13, 8, 0, tzinfo=UTC)
H = timedelta(hours=1)


def due(sid: str, machine: str, row: int, column: int, hours: float, spread_h: float = 0.1) -> Due:
    return Due(sid, machine, row, column, NOW + hours * H, NOW + (hours - spread_h) * H)


def test_walking_order_turns_at_each_row_end() -> None:
    cells = [(1, 3), (2, 1), (1, 1), (2, 3), (3, 2)]
    assert sorted(cells, key=lambda c: walking_key(*c)) == [(1, 1), (1, 3), (2, 3), (2, 1), (3, 2)]


def test_plan_groups_visits_and_orders_them() -> None:
    dues = [
        due("A-1", "A", 2, 1, 1.0), due("A-2", "A", 2, 1, 1.3),  # same machine, 18 min apart: one visit
        due("A-3", "A", 2, 1, 3.5),  # the same machine later: a second visit
        due("B-1", "B", 1, 5, 2.0), due("C-1", "C", 2, 4, 0.5),
        due("D-1", "D", 1, 1, 9.0),  # beyond the horizon
    ]
    visits = plan(dues, NOW, 4 * H, timedelta(minutes=15), timedelta(minutes=30))
    assert [(v.machine_id, [j.spindle_id for j in v.jobs]) for v in visits] == [
        ("B", ["B-1"]), ("C", ["C-1"]), ("A", ["A-1", "A-2"]), ("A", ["A-3"])]
    a_first = visits[2]
    assert a_first.due_at == NOW + (0.9 * H) - timedelta(minutes=15)  # interval's lower end minus the lead
    assert a_first.machine_stops_at == NOW + 1.0 * H
    nxt = next_visit(visits)
    assert nxt is not None and nxt.machine_id == "C"


def test_overdue_jobs_are_due_now() -> None:
    visits = plan([due("X-1", "X", 1, 1, 0.1, spread_h=0.3)], NOW, 4 * H, timedelta(minutes=15), timedelta(0))
    assert visits[0].due_at == NOW and next_visit([]) is None
