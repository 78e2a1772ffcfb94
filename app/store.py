"""Reads and writes of the workshop store: thin functions over SQLAlchemy sessions.

Writes are all-or-nothing per call: a batch that fails validation or hits an unknown spindle stores
nothing. Idempotency is by ``client_id``: a retried batch returns the ids stored the first time.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from datetime import UTC, datetime

from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.db.models import READING_COLUMNS, Machine, Measurement, Replacement, Spindle, SpindleState, WorkerHeartbeat
from app.layout import Layout
from app.schemas import MarginPublic, MeasurementCreate, StoredItem
from app.yarn import margin_pct, remaining_length_m, remaining_mass_g, status_of


class UnknownSpindleError(Exception):
    def __init__(self, spindle_ids: Sequence[str]) -> None:
        super().__init__(f"unknown spindle(s): {', '.join(sorted(set(spindle_ids)))}")
        self.spindle_ids = list(spindle_ids)


def utcnow() -> datetime:
    return datetime.now(UTC)


def as_utc(value: datetime) -> datetime:
    """SQLite returns naive datetimes for timezone columns; they were stored as UTC."""
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


def sync_layout(session: Session, layout: Layout) -> None:
    """Make the machines and spindles tables match the layout; spindles no longer in it are kept (with
    their history) but marked inactive."""
    machines = {m.id: m for m in session.scalars(select(Machine))}
    for spec in layout.machines:
        row = machines.get(spec.id)
        if row is None:
            session.add(Machine(id=spec.id, row=spec.row, column=spec.column))
        else:
            row.row, row.column = spec.row, spec.column
    session.flush()
    spindles = {s.id: s for s in session.scalars(select(Spindle))}
    for sid, sp in layout.spindles.items():
        row_s = spindles.get(sid)
        if row_s is None:
            session.add(Spindle(id=sid, machine_id=sp.machine_id, creel_position=sp.position,
                                bobbin_type=sp.bobbin_type, active=True))
        else:
            row_s.machine_id, row_s.creel_position = sp.machine_id, sp.position
            row_s.bobbin_type, row_s.active = sp.bobbin_type, True
    for sid, row_s in spindles.items():
        if sid not in layout.spindles:
            row_s.active = False


def _insert(session: Session, items: Sequence[MeasurementCreate], now: datetime) -> list[StoredItem]:
    client_ids = [m.client_id for m in items]
    existing = {m.client_id: m.id for m in session.scalars(
        select(Measurement).where(Measurement.client_id.in_(client_ids)))}
    known = set(session.scalars(select(Spindle.id).where(Spindle.id.in_({m.spindle_id for m in items}))))
    missing = [m.spindle_id for m in items if m.spindle_id not in known]
    if missing:
        raise UnknownSpindleError(missing)
    out: list[StoredItem] = []
    seen: dict[str, int] = {}
    for m in items:
        if m.client_id in existing:
            out.append(StoredItem(client_id=m.client_id, id=existing[m.client_id], created=False))
            continue
        if m.client_id in seen:  # the same id twice in one batch: one measurement
            out.append(StoredItem(client_id=m.client_id, id=seen[m.client_id], created=False))
            continue
        row = Measurement(
            client_id=m.client_id, spindle_id=m.spindle_id, measured_at=m.measured_at.astimezone(UTC),
            received_at=now, radius_mm=m.radius_mm, core_radius_mm=m.core_radius_mm, core_source=m.core_source,
            margin_mm=m.margin_mm, uncertainty_mm=m.uncertainty_mm, distance_mm=m.distance_mm,
            flags=list(m.flags), method=m.method, source=m.source, camera_id=m.camera_id, station=m.station,
        )
        session.add(row)
        session.flush()
        seen[m.client_id] = row.id
        _update_state(session, row)
        out.append(StoredItem(client_id=m.client_id, id=row.id, created=True))
    return out


def _update_state(session: Session, row: Measurement) -> None:
    state = session.get(SpindleState, row.spindle_id)
    if state is not None and as_utc(state.measured_at) > as_utc(row.measured_at):
        return  # an older measurement arriving late changes history, not the current state
    values = {name: getattr(row, name) for name in READING_COLUMNS}
    values["flags"] = list(row.flags)
    values["measurement_id"] = row.id
    if state is None:
        session.add(SpindleState(spindle_id=row.spindle_id, **values))
    else:
        for key, value in values.items():
            setattr(state, key, value)


def store_measurements(session: Session, items: Sequence[MeasurementCreate]) -> list[StoredItem]:
    """Store a batch in one transaction; commits. A concurrent duplicate is resolved by retrying once."""
    now = utcnow()
    for attempt in range(2):
        try:
            out = _insert(session, items, now)
            session.commit()
            return out
        except IntegrityError:
            session.rollback()
            if attempt == 1:
                raise
        except Exception:
            session.rollback()
            raise
    raise AssertionError("unreachable")


def record_replacement(session: Session, spindle_id: str, replaced_at: datetime, operator: str | None,
                       note: str | None, client_id: str | None) -> tuple[Replacement, bool]:
    if session.get(Spindle, spindle_id) is None:
        raise UnknownSpindleError([spindle_id])
    if client_id is not None:
        found = session.scalars(select(Replacement).where(Replacement.client_id == client_id)).first()
        if found is not None:
            return found, False
    row = Replacement(spindle_id=spindle_id, replaced_at=replaced_at.astimezone(UTC), operator=operator, note=note,
                      client_id=client_id)
    session.add(row)
    session.commit()
    return row, True


def margin_view(layout: Layout, spindle_id: str, state: SpindleState | None, now: datetime,
                stale_after_s: float) -> MarginPublic:
    """The MES view of one spindle from its latest state and the layout's bobbin type (pure)."""
    sp = layout.spindles[spindle_id]
    if state is None:
        return MarginPublic(spindle=spindle_id, machine=sp.machine_id, position=sp.position, status="unknown",
                            radius_mm=None, core_radius_mm=None, margin_mm=None, margin_pct=None,
                            remaining_mass_g=None, remaining_length_m=None, uncertainty_mm=None, measured_at=None,
                            age_s=None, method=None, source=None, flags=[])
    measured_at = as_utc(state.measured_at)
    age = max((now - measured_at).total_seconds(), 0.0)
    core = state.core_radius_mm if state.core_radius_mm is not None else sp.spec.core_radius_mm
    margin = state.radius_mm - core
    pct = margin_pct(state.radius_mm, core, sp.spec)
    mass = remaining_mass_g(state.radius_mm, core, sp.spec)
    status = status_of(margin, pct, age, sp.spec, stale_after_s)
    return MarginPublic(
        spindle=spindle_id, machine=sp.machine_id, position=sp.position, status=status.value,
        radius_mm=round(state.radius_mm, 3), core_radius_mm=round(core, 3), margin_mm=round(margin, 3),
        margin_pct=round(pct, 2), remaining_mass_g=round(mass, 1),
        remaining_length_m=round(remaining_length_m(mass, sp.spec), 1), uncertainty_mm=round(state.uncertainty_mm, 4),
        measured_at=measured_at, age_s=round(age, 1), method=state.method, source=state.source,
        flags=list(state.flags or []),
    )


def states(session: Session, spindle_ids: Iterable[str]) -> dict[str, SpindleState]:
    ids = list(spindle_ids)
    if not ids:
        return {}
    return {s.spindle_id: s for s in session.scalars(select(SpindleState).where(SpindleState.spindle_id.in_(ids)))}


def last_measurement_at(session: Session) -> datetime | None:
    value = session.scalar(select(func.max(SpindleState.measured_at)))
    return None if value is None else as_utc(value)


def workers(session: Session) -> list[WorkerHeartbeat]:
    return list(session.scalars(select(WorkerHeartbeat).order_by(WorkerHeartbeat.worker_id)))
