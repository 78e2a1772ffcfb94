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
          "spindle_forecast"}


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
