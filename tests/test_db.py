"""Migrations against real databases: from empty, down and up again, and models equal to migrations."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect

from app.db import migrate
from app.db.engine import make_engine
from app.db.models import Base

TABLES = {"machines", "spindles", "measurements", "spindle_state", "replacements", "worker_heartbeats",
          "spindle_forecast", "machine_states", "bobbin_changes", "measurement_pictures"}


def test_upgrade_downgrade_upgrade(database_url: str) -> None:
    engine = make_engine(database_url)
    try:
        assert migrate.current_revision(engine) is None
        migrate.upgrade(database_url)
        assert set(inspect(engine).get_table_names()) >= TABLES
        assert migrate.current_revision(engine) == migrate.head_revision(database_url)
        migrate.downgrade(database_url, "base")
        assert not TABLES & set(inspect(engine).get_table_names())
        migrate.upgrade(database_url)
        migrate.check_at_head(engine, database_url)
    finally:
        engine.dispose()


def test_models_and_migrations_agree(database_url: str) -> None:
    migrate.upgrade(database_url)
    engine = make_engine(database_url)
    try:
        with engine.connect() as conn:
            diff = compare_metadata(MigrationContext.configure(conn, opts={"compare_type": True}), Base.metadata)
        assert diff == [], f"models differ from the migrations: {diff}"
    finally:
        engine.dispose()


def test_sqlite_pragmas(tmp_path: Path) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'p.db'}")
    with engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
        assert conn.exec_driver_sql("PRAGMA busy_timeout").scalar() == 5000
    engine.dispose()


def test_service_refuses_a_schema_that_is_behind(tmp_path: Path) -> None:
    env = {"YARN_DATABASE_URL": f"sqlite:///{tmp_path / 'behind.db'}", "PATH": "/usr/bin:/bin"}
    proc = subprocess.run([sys.executable, "-m", "app.cli", "serve", "--port", "1"], env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 1
    assert "yarn-margin db upgrade" in proc.stderr and "Traceback" not in proc.stderr
    up = subprocess.run([sys.executable, "-m", "app.cli", "db", "upgrade"], env=env, capture_output=True, text=True,
                        timeout=120)
    head = migrate.head_revision(env["YARN_DATABASE_URL"])
    assert up.returncode == 0 and f"schema revision: {head} (head {head})" in up.stdout


def _populate(database_url: str, layout_yaml: str, folder: Path) -> None:
    """A shop with history in every table, written through the store as the service writes it."""
    from datetime import UTC, datetime, timedelta

    from app.contract import MeasurementCreate, WorkerHeartbeatCreate
    from app.db.engine import make_sessionmaker
    from app.layout import load_layout
    from app.store import (
        Picture,
        record_heartbeat,
        record_machine_state,
        record_replacement,
        store_measurements,
        store_with_picture,
        sync_layout,
    )

    path = folder / "layout.yaml"
    path.write_text(layout_yaml)
    layout = load_layout(path)
    engine = make_engine(database_url)
    t0 = datetime(2026, 12, 13, 8, tzinfo=UTC)
    try:
        with make_sessionmaker(engine)() as session:
            sync_layout(session, layout)
            session.commit()
            items = [MeasurementCreate(client_id=f"c{i}-{sid}", spindle_id=sid,
                                       measured_at=t0 + timedelta(minutes=10 * i),
                                       radius_mm=80.0 - i, uncertainty_mm=0.05, core_radius_mm=19.0,
                                       core_source="measured", flags=["low_match_score"] if i == 2 else [],
                                       shape="cylinder", camera_id="cam", station=f"S-{sid}")
                     for i in range(4) for sid in layout.spindles]
            store_measurements(session, items, layout)
            # A new bobbin on M3-1, confirmed by the next reading: a detected change.
            store_measurements(session, [MeasurementCreate(client_id=f"new-{i}", spindle_id="M3-1",
                                                           measured_at=t0 + timedelta(minutes=40 + 10 * i),
                                                           radius_mm=105.0 - i, uncertainty_mm=0.05)
                                         for i in range(2)], layout)
            store_with_picture(session, MeasurementCreate(client_id="adhoc-1", spindle_id="M1-1", source="adhoc",
                                                          measured_at=t0 + timedelta(hours=1), radius_mm=70.0,
                                                          uncertainty_mm=0.05), layout,
                               Picture("image/jpeg", 4, 2, b"\xff\xd8 not really a picture"), kept=10)
            record_machine_state(session, layout, "M2", False, t0 + timedelta(hours=1), t0 + timedelta(hours=1))
            record_replacement(session, "M1-4", t0 + timedelta(hours=2), "ana", "swap", "rep-1")
            record_heartbeat(session, "robot-1", WorkerHeartbeatCreate(camera_state="running", queue_length=3,
                                                                       last_station="S-M1-1", frames=12),
                             t0 + timedelta(hours=1))
    finally:
        engine.dispose()


def _tables(database_url: str) -> dict[str, dict[str, list[tuple[object, ...]]]]:
    """Every table's rows, sorted, column by column: {table: {column: values in row order}}."""
    from sqlalchemy import MetaData, select

    engine = make_engine(database_url)
    try:
        meta = MetaData()
        meta.reflect(engine)
        out: dict[str, dict[str, list[tuple[object, ...]]]] = {}
        with engine.connect() as conn:
            for name, table in meta.tables.items():
                if name == "alembic_version":
                    continue
                cols = sorted(c.name for c in table.columns)
                key = [table.c[c.name] for c in table.primary_key.columns]
                rows = conn.execute(select(*[table.c[c] for c in cols]).order_by(*key)).all()
                out[name] = {c: [repr(r[i]) for r in rows] for i, c in enumerate(cols)}  # type: ignore[misc]
        return out
    finally:
        engine.dispose()


def test_a_downgrade_and_upgrade_keep_every_row(database_url: str, tmp_path: Path) -> None:
    """Issue 14: on SQLite, the batch rebuild of ``measurements`` ran with foreign keys on, and the delete
    cascaded: `db downgrade` emptied spindle_state (12 rows to 0). Each step down and back up must keep every
    row of every table; only what a step drops (its columns, its table) is gone after it."""
    from tests.conftest import TEST_LAYOUT

    migrate.upgrade(database_url)
    _populate(database_url, TEST_LAYOUT, tmp_path)
    before = _tables(database_url)
    assert all(before[t] and len(next(iter(before[t].values()))) > 0 for t in TABLES), "every table holds rows"
    for revision in ("0005", "0004", "0003", "0002", "0001"):
        migrate.downgrade(database_url, revision)
        down = _tables(database_url)
        for table, columns in down.items():
            for column, values in columns.items():
                assert values == before[table][column], f"downgrade to {revision}: {table}.{column} changed"
        migrate.upgrade(database_url)
        up = _tables(database_url)
        for table, columns in down.items():
            for column, values in columns.items():
                assert up[table][column] == values, f"upgrade from {revision}: {table}.{column} changed"
        assert set(up) == set(before)
