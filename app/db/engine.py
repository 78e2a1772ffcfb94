"""The engine factory: SQLite with WAL, a busy timeout and foreign keys on; PostgreSQL as given.

SQLite and several writers (issue 14: 8 robots posting batches got 500 "database is locked"). A write that
starts as a plain (deferred) transaction reads first and asks for the write lock later; when another
writer committed in between, SQLite cannot wait for the lock and fails at once, whatever the busy timeout.
So a session made by ``make_sessionmaker(engine, write=True)`` begins with ``BEGIN IMMEDIATE``: it takes the
write lock first, waiting up to the busy timeout for it, and then cannot fail for that reason. Reads stay
deferred and never wait (WAL). The driver's own transaction handling is switched off so that SQLAlchemy
emits these BEGINs itself (the recipe of SQLAlchemy's SQLite dialect notes).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sqlalchemy import Connection, Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

SQLITE_BUSY_TIMEOUT_MS = 5000
# The polled margin read runs on the event loop on SQLite (app.api.deps.LoopReader): a read in WAL mode never
# waits for writers, and this bounds the rare wait it can have (a checkpoint restarting the log, recovery)
# so that it cannot stall the loop; past it the read is a 503, retried by the MES's next poll.
SQLITE_LOOP_READ_TIMEOUT_MS = 50
WRITE_OPTION = "yarn_write"  # execution option: this connection's transactions write (BEGIN IMMEDIATE)


def make_engine(url: str, busy_timeout_ms: int = SQLITE_BUSY_TIMEOUT_MS, pool_size: int = 20) -> Engine:
    """The service's engine; ``busy_timeout_ms`` and ``pool_size`` are SQLite's (PostgreSQL: as given)."""
    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite":
        if parsed.database and parsed.database != ":memory:":
            Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
        # A pool as large as the server's concurrency: an overflow connection is closed after each use, and
        # closing a SQLite connection in WAL mode costs a checkpoint attempt.
        engine = create_engine(url, connect_args={"check_same_thread": False, "timeout": busy_timeout_ms / 1000},
                               pool_size=pool_size, max_overflow=pool_size)

        @event.listens_for(engine, "connect")
        def _sqlite_pragmas(dbapi_connection: Any, _record: Any) -> None:
            dbapi_connection.isolation_level = None  # SQLAlchemy emits BEGIN, below
            cur = dbapi_connection.cursor()
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute(f"PRAGMA busy_timeout={busy_timeout_ms}")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA synchronous=NORMAL")
            cur.close()

        @event.listens_for(engine, "begin")
        def _sqlite_begin(conn: Connection) -> None:
            conn.exec_driver_sql("BEGIN IMMEDIATE" if conn.get_execution_options().get(WRITE_OPTION) else "BEGIN")

        return engine
    return create_engine(url, pool_pre_ping=True, pool_size=10, max_overflow=10)


def make_sessionmaker(engine: Engine, write: bool = False) -> sessionmaker[Session]:
    """Sessions on ``engine``; ``write=True`` for the sessions of requests that write (see above)."""
    bind = engine.execution_options(**{WRITE_OPTION: True}) if write else engine
    return sessionmaker(bind, expire_on_commit=False)
