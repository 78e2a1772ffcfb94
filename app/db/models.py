"""The stored workshop: machines, spindles, every measurement, the latest state per spindle, bobbin
changes and the capture worker's heartbeat. Times are stored as timezone-aware UTC."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import JSON, DateTime, Float, ForeignKey, Index, Integer, LargeBinary, String, UniqueConstraint
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

from app.contract import READING_FIELDS


class Base(DeclarativeBase):
    pass


class Machine(Base):
    __tablename__ = "machines"

    id: Mapped[str] = mapped_column(String(64), primary_key=True)
    row: Mapped[int] = mapped_column(Integer)
    column: Mapped[int] = mapped_column(Integer)


class Spindle(Base):
    """A creel position; its bobbin type is copied from the layout at every load."""

    __tablename__ = "spindles"

    id: Mapped[str] = mapped_column(String(64), primary_key=True)
    machine_id: Mapped[str] = mapped_column(ForeignKey("machines.id", ondelete="CASCADE"), index=True)
    creel_position: Mapped[int] = mapped_column(Integer)
    bobbin_type: Mapped[str] = mapped_column(String(64))
    active: Mapped[bool] = mapped_column(default=True)


class _Reading:
    """The columns a measurement and the latest state of a spindle share."""

    measured_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    radius_mm: Mapped[float] = mapped_column(Float)
    core_radius_mm: Mapped[float | None] = mapped_column(Float)
    core_source: Mapped[str | None] = mapped_column(String(16))
    margin_mm: Mapped[float | None] = mapped_column(Float)
    uncertainty_mm: Mapped[float] = mapped_column(Float)
    distance_mm: Mapped[float | None] = mapped_column(Float)
    flags: Mapped[list[str]] = mapped_column(JSON, default=list)
    method: Mapped[str] = mapped_column(String(16))
    source: Mapped[str] = mapped_column(String(16))  # app.core.vocabulary.Source
    shape: Mapped[str | None] = mapped_column(String(16))  # cylinder | cone | unknown (issue 6)
    half_angle_deg: Mapped[float | None] = mapped_column(Float)
    radius_profile_mm: Mapped[dict[str, float] | None] = mapped_column(JSON)
    yarn_volume_cm3: Mapped[float | None] = mapped_column(Float)


# The reading's fields (app.contract.Reading, declared there once), with when and by what it was made.
READING_COLUMNS = ("measured_at", "source", *READING_FIELDS)


class Measurement(_Reading, Base):
    """Every measurement ever stored. ``client_id`` makes a retried post idempotent."""

    __tablename__ = "measurements"
    __table_args__ = (Index("ix_measurements_spindle_time", "spindle_id", "measured_at"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    client_id: Mapped[str] = mapped_column(String(128), unique=True)
    spindle_id: Mapped[str] = mapped_column(ForeignKey("spindles.id", ondelete="CASCADE"))
    received_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    camera_id: Mapped[str | None] = mapped_column(String(64))
    station: Mapped[str | None] = mapped_column(String(64))


class SpindleState(_Reading, Base):
    """The latest measurement of each spindle, so that the polled read never scans history."""

    __tablename__ = "spindle_state"

    spindle_id: Mapped[str] = mapped_column(ForeignKey("spindles.id", ondelete="CASCADE"), primary_key=True)
    measurement_id: Mapped[int] = mapped_column(ForeignKey("measurements.id", ondelete="CASCADE"))


class Replacement(Base):
    """An operator's record of a bobbin change."""

    __tablename__ = "replacements"
    __table_args__ = (UniqueConstraint("client_id", name="uq_replacements_client_id"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    client_id: Mapped[str | None] = mapped_column(String(128))
    spindle_id: Mapped[str] = mapped_column(ForeignKey("spindles.id", ondelete="CASCADE"), index=True)
    replaced_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    operator: Mapped[str | None] = mapped_column(String(64))
    note: Mapped[str | None] = mapped_column(String(500))


class WorkerHeartbeat(Base):
    """The capture worker's last report (the worker issue fills it)."""

    __tablename__ = "worker_heartbeats"

    worker_id: Mapped[str] = mapped_column(String(64), primary_key=True)
    reported_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    last_frame_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    camera_state: Mapped[str] = mapped_column(String(32))
    queue_length: Mapped[int] = mapped_column(Integer, default=0)
    last_station: Mapped[str | None] = mapped_column(String(64))
    errors: Mapped[list[str]] = mapped_column(JSON, default=list)
    # Counters since the worker started (issue 13): a worker that never had a frame, frames skipped by
    # reason, capture restarts.
    started_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    frames: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    skipped: Mapped[dict[str, int] | None] = mapped_column(JSON)
    restarts: Mapped[int] = mapped_column(Integer, default=0, server_default="0")


class MachineState(Base):
    """The loom's own state as the MES reports it (PUT /machines/{id}/state, issue 12)."""

    __tablename__ = "machine_states"

    machine_id: Mapped[str] = mapped_column(ForeignKey("machines.id", ondelete="CASCADE"), primary_key=True)
    state: Mapped[str] = mapped_column(String(16))  # running | stopped
    since: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    reported_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))


class BobbinChange(Base):
    """A bobbin change the run-out model detected in the readings, with its evidence (issue 12). Operators'
    changes are in ``replacements``; GET /spindles/{id}/changes lists both."""

    __tablename__ = "bobbin_changes"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    spindle_id: Mapped[str] = mapped_column(ForeignKey("spindles.id", ondelete="CASCADE"), index=True)
    changed_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))  # the first reading of the new one
    detected_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))  # the reading that decided it
    evidence: Mapped[dict[str, object]] = mapped_column(JSON)


class SpindleForecast(Base):
    """The run-out model's incremental state per spindle (app.core.forecast.Filter as JSON)."""

    __tablename__ = "spindle_forecast"

    spindle_id: Mapped[str] = mapped_column(ForeignKey("spindles.id", ondelete="CASCADE"), primary_key=True)
    state: Mapped[dict[str, object]] = mapped_column(JSON)
    updated_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))


class MeasurementPicture(Base):
    """The annotated picture of an ad-hoc measurement stored under a spindle (POST /measure with
    ``overlay=true``, issue 16): what the measurement saw, drawn by ``app.core.vision.draw``. Bounded in size
    (YARN_PICTURE_MAX_BYTES) and count (YARN_PICTURES_KEPT: the oldest go first)."""

    __tablename__ = "measurement_pictures"

    measurement_id: Mapped[int] = mapped_column(ForeignKey("measurements.id", ondelete="CASCADE"), primary_key=True)
    media_type: Mapped[str] = mapped_column(String(32))
    width: Mapped[int] = mapped_column(Integer)
    height: Mapped[int] = mapped_column(Integer)
    data: Mapped[bytes] = mapped_column(LargeBinary)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), index=True)
