"""Reads and writes of the workshop store: thin functions over SQLAlchemy sessions.

Writes are all-or-nothing per call: a batch that fails validation or hits an unknown spindle stores
nothing. Idempotency is by ``client_id``: a retried batch returns the ids stored the first time.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any, cast

from sqlalchemy import bindparam, delete, func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.contract import READING_FIELDS, MeasurementCreate, WorkerHeartbeatCreate, as_utc
from app.core import forecast as fc
from app.core.camera_health import CameraReport
from app.core.views import StateView
from app.core.vocabulary import CoreSource, MachineRun
from app.core.yarn import shape_flags
from app.db.models import (
    READING_COLUMNS,
    BobbinChange,
    Machine,
    MachineState,
    Measurement,
    MeasurementPicture,
    Replacement,
    Spindle,
    SpindleForecast,
    SpindleState,
    WorkerHeartbeat,
)
from app.layout import Layout
from app.schemas import StoredItem


class UnknownSpindleError(Exception):
    def __init__(self, spindle_ids: Sequence[str]) -> None:
        super().__init__(f"unknown spindle(s): {', '.join(sorted(set(spindle_ids)))}")
        self.spindle_ids = list(spindle_ids)


def utcnow() -> datetime:
    return datetime.now(UTC)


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


def _update_forecasts(session: Session, layout: Layout, rows: list[Measurement], now: datetime) -> None:
    """Fold new measurements into each spindle's run-out model, in time order (O(1) per measurement)."""
    for row in sorted(rows, key=lambda r: (r.spindle_id, as_utc(r.measured_at))):
        sp = layout.spindles.get(row.spindle_id)
        if sp is None:
            continue
        stored = session.get(SpindleForecast, row.spindle_id)
        f = fc.from_json(stored.state if stored else None)
        reading = fc.Reading(as_utc(row.measured_at), row.radius_mm, row.uncertainty_mm,
                             row.core_radius_mm if row.core_source == CoreSource.MEASURED else None, tuple(row.flags))
        update = fc.observe(f, reading, sp.spec)
        if update.change is not None:
            c = update.change
            evidence = {"before_radius_mm": round(c.before_radius_mm, 3),
                        "after_radius_mm": round(c.after_radius_mm, 3),
                        "confirmed_by_next_reading": c.confirmed_by_next, "measurement_id": row.id}
            session.add(BobbinChange(spindle_id=row.spindle_id, changed_at=c.changed_at,
                                     detected_at=reading.measured_at, evidence=evidence))
        _save_forecast(session, row.spindle_id, update.filter, stored, now)


def _save_forecast(session: Session, spindle_id: str, f: fc.Filter, stored: SpindleForecast | None,
                   now: datetime) -> None:
    if stored is None:
        session.add(SpindleForecast(spindle_id=spindle_id, state=fc.to_json(f), updated_at=now))
        session.flush()
    else:
        stored.state, stored.updated_at = fc.to_json(f), now


def forecasts(session: Session, spindle_ids: Iterable[str]) -> dict[str, fc.Filter]:
    ids = list(spindle_ids)
    if not ids:
        return {}
    rows = session.scalars(select(SpindleForecast).where(SpindleForecast.spindle_id.in_(ids)))
    return {r.spindle_id: fc.from_json(r.state) for r in rows}


def _insert(session: Session, items: Sequence[MeasurementCreate], now: datetime,
            layout: Layout | None = None) -> list[StoredItem]:
    client_ids = [m.client_id for m in items]
    existing = {m.client_id: m.id for m in session.scalars(
        select(Measurement).where(Measurement.client_id.in_(client_ids)))}
    known = set(session.scalars(select(Spindle.id).where(Spindle.id.in_({m.spindle_id for m in items}))))
    missing = [m.spindle_id for m in items if m.spindle_id not in known]
    if missing:
        raise UnknownSpindleError(missing)
    out: list[StoredItem] = []
    seen: dict[str, int] = {}
    new_rows: list[Measurement] = []
    replaced = last_replacements(session, known)
    for m in items:
        if m.client_id in existing:
            out.append(StoredItem(client_id=m.client_id, id=existing[m.client_id], created=False))
            continue
        if m.client_id in seen:  # the same id twice in one batch: one measurement
            out.append(StoredItem(client_id=m.client_id, id=seen[m.client_id], created=False))
            continue
        flags = list(m.flags)
        if layout is not None and m.spindle_id in layout.spindles:
            flags += [f for f in shape_flags(m.shape, layout.spindles[m.spindle_id].shape) if f not in flags]
        row = Measurement(**{**m.model_dump(include=set(READING_FIELDS)), "flags": flags},
                          client_id=m.client_id, spindle_id=m.spindle_id, measured_at=m.measured_at.astimezone(UTC),
                          received_at=now, source=m.source, camera_id=m.camera_id, station=m.station)
        session.add(row)
        session.flush()
        seen[m.client_id] = row.id
        _update_state(session, row, replaced.get(row.spindle_id))
        new_rows.append(row)
        out.append(StoredItem(client_id=m.client_id, id=row.id, created=True))
    if layout is not None:
        _update_forecasts(session, layout, new_rows, now)
    return out


def last_replacements(session: Session, spindle_ids: Iterable[str]) -> dict[str, datetime]:
    """When each spindle's bobbin was last changed by an operator (spindles never changed are absent)."""
    ids = list(spindle_ids)
    if not ids:
        return {}
    rows = session.execute(select(Replacement.spindle_id, func.max(Replacement.replaced_at))
                           .where(Replacement.spindle_id.in_(ids)).group_by(Replacement.spindle_id))
    return {sid: as_utc(at) for sid, at in rows if at is not None}


def _update_state(session: Session, row: Measurement, replaced_at: datetime | None) -> None:
    if replaced_at is not None and as_utc(row.measured_at) < replaced_at:
        return  # a reading of the bobbin taken off: history, never the spindle's current state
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


def store_measurements(session: Session, items: Sequence[MeasurementCreate], layout: Layout | None = None
                       ) -> list[StoredItem]:
    """Store a batch in one transaction (with the run-out models, given the layout); commits. A concurrent
    duplicate is resolved by retrying once."""
    now = utcnow()
    for attempt in range(2):
        try:
            out = _insert(session, items, now, layout)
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


@dataclass(frozen=True)
class Picture:
    """An annotated picture of what a measurement saw (``app.core.vision.draw``)."""

    media_type: str
    width: int
    height: int
    data: bytes


def store_with_picture(session: Session, item: MeasurementCreate, layout: Layout | None, picture: Picture | None,
                       kept: int) -> StoredItem:
    """Store one ad-hoc reading and its picture in one transaction, then keep only the newest ``kept``
    pictures (their readings stay); commits. Either both are stored or neither."""
    now = utcnow()
    try:
        [out] = _insert(session, [item], now, layout)
        if picture is not None and kept > 0 and out.created:
            session.add(MeasurementPicture(measurement_id=out.id, media_type=picture.media_type, width=picture.width,
                                           height=picture.height, data=picture.data, created_at=now))
            session.flush()
            newest = (select(MeasurementPicture.measurement_id)
                      .order_by(MeasurementPicture.created_at.desc(), MeasurementPicture.measurement_id.desc())
                      .limit(kept))
            session.execute(delete(MeasurementPicture).where(MeasurementPicture.measurement_id.not_in(newest)))
        session.commit()
        return out
    except Exception:
        session.rollback()
        raise


def picture_of(session: Session, measurement_id: int) -> Picture | None:
    row = session.get(MeasurementPicture, measurement_id)
    return None if row is None else Picture(row.media_type, row.width, row.height, row.data)


def with_pictures(session: Session, measurement_ids: Iterable[int]) -> set[int]:
    """Which of these measurements have a stored picture."""
    ids = list(measurement_ids)
    if not ids:
        return set()
    return set(session.scalars(select(MeasurementPicture.measurement_id)
                               .where(MeasurementPicture.measurement_id.in_(ids))))


def record_machine_state(session: Session, layout: Layout, machine_id: str, running: bool, since: datetime,
                         now: datetime) -> MachineState:
    """The MES reports the loom running or standing since ``since``: stored, and folded into every one of its
    spindles' run-out models (a standing loom's forecasts hold still). Commits."""
    row = session.get(MachineState, machine_id)
    if row is None:
        row = MachineState(machine_id=machine_id, state=MachineRun.RUNNING if running else MachineRun.STOPPED,
                           since=since, reported_at=now)
        session.add(row)
    else:
        row.state, row.since, row.reported_at = (MachineRun.RUNNING if running else MachineRun.STOPPED), since, now
    for sid in layout.spindles_of(machine_id):
        stored = session.get(SpindleForecast, sid)
        _save_forecast(session, sid, fc.machine_state(fc.from_json(stored.state if stored else None), running, since),
                       stored, now)
    session.commit()
    return row


def changes(session: Session, spindle_id: str, limit: int) -> list[dict[str, object]]:
    """Detected and operator-posted bobbin changes of a spindle, newest first, with their evidence."""
    detected = session.scalars(select(BobbinChange).where(BobbinChange.spindle_id == spindle_id)
                               .order_by(BobbinChange.changed_at.desc()).limit(limit))
    posted = session.scalars(select(Replacement).where(Replacement.spindle_id == spindle_id)
                             .order_by(Replacement.replaced_at.desc()).limit(limit))
    out: list[dict[str, object]] = [
        {"changed_at": as_utc(c.changed_at), "source": "detected", "detected_at": as_utc(c.detected_at),
         "evidence": dict(c.evidence), "operator": None, "note": None} for c in detected]
    out += [{"changed_at": as_utc(r.replaced_at), "source": "operator", "detected_at": None, "evidence": None,
             "operator": r.operator, "note": r.note} for r in posted]
    return sorted(out, key=lambda c: c["changed_at"], reverse=True)[:limit]  # type: ignore[arg-type,return-value]


def readings_since(session: Session, spindle_id: str, since: datetime, limit: int) -> list[Measurement]:
    """A spindle's readings measured at or after ``since``, oldest first, at most the newest ``limit``."""
    rows = list(session.scalars(select(Measurement).where(Measurement.spindle_id == spindle_id,
                                                          Measurement.measured_at >= since)
                                .order_by(Measurement.measured_at.desc(), Measurement.id.desc()).limit(limit)))
    return rows[::-1]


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
    state = session.get(SpindleState, spindle_id)
    if state is not None and as_utc(state.measured_at) < replaced_at.astimezone(UTC):
        # The last reading was of the bobbin taken off: the margin read must not go on showing it (it showed
        # `low` while the prediction said 0 readings). Until the new bobbin is read, the spindle is unknown.
        session.delete(state)
    stored = session.get(SpindleForecast, spindle_id)
    # The next reading starts a new series (no need to detect the change).
    _save_forecast(session, spindle_id, fc.replaced(fc.from_json(stored.state if stored else None),
                                                    replaced_at.astimezone(UTC)), stored, utcnow())
    session.commit()
    return row, True


_STATE_COLUMNS = ("measurement_id", "measured_at", "radius_mm", "core_radius_mm", "uncertainty_mm", "flags",
                  "method", "source", "shape", "half_angle_deg")
MARGIN_INPUTS = (
    select(*(SpindleState.__table__.c[name] for name in _STATE_COLUMNS), SpindleForecast.state.label("forecast"))
    .select_from(Spindle)
    .outerjoin(SpindleState, SpindleState.spindle_id == Spindle.id)
    .outerjoin(SpindleForecast, SpindleForecast.spindle_id == Spindle.id)
    .where(Spindle.id == bindparam("spindle_id"))
)


def margin_inputs(session: Session, spindle_id: str) -> tuple[StateView | None, fc.Filter | None]:
    """A spindle's state and run-out model in one primary-key query: the polled MES read.

    On the session's connection with a Core statement, not ``session.get`` twice: the ORM's identity map
    and loading cost several times the query itself at the MES's polling rates (bench/api_load.py)."""
    return margin_inputs_of(session.connection().execute(MARGIN_INPUTS, {"spindle_id": spindle_id}).first())


def margin_inputs_of(row: Any) -> tuple[StateView | None, fc.Filter | None]:
    """The state and run-out model in a row of ``MARGIN_INPUTS`` (None: the spindle is not in the database)."""
    if row is None:
        return None, None
    state = None if row.measurement_id is None else cast(StateView, row)
    return state, None if row.forecast is None else fc.from_json(row.forecast)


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


def record_heartbeat(session: Session, worker_id: str, beat: WorkerHeartbeatCreate, now: datetime) -> WorkerHeartbeat:
    """Upsert the worker's last report; commits."""
    row = session.get(WorkerHeartbeat, worker_id)
    if row is None:
        row = WorkerHeartbeat(worker_id=worker_id)
        session.add(row)
    row.reported_at = now
    row.last_frame_at = beat.last_frame_at
    row.camera_state = beat.camera_state
    row.queue_length = beat.queue_length
    row.last_station = beat.last_station
    row.errors = list(beat.errors)
    row.started_at = beat.started_at
    row.frames = beat.frames
    row.skipped = dict(beat.skipped)
    row.restarts = beat.restarts
    session.commit()
    return row


def camera_report(row: WorkerHeartbeat) -> CameraReport:
    """The fields of a stored heartbeat that ``app.core.camera_health`` judges."""
    errors = list(row.errors or [])
    last_frame = None if row.last_frame_at is None else as_utc(row.last_frame_at)
    started = None if row.started_at is None else as_utc(row.started_at)
    return CameraReport(row.worker_id, row.camera_state, last_frame, started, as_utc(row.reported_at),
                        errors[-1] if errors else None)


def retire_worker(session: Session, worker_id: str) -> bool:
    """Remove a worker's record (it was taken out of service); False when there is none. Commits."""
    row = session.get(WorkerHeartbeat, worker_id)
    if row is None:
        return False
    session.delete(row)
    session.commit()
    return True
