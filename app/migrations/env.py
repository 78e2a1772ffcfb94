"""Alembic environment: the models' metadata, and the URL from the caller or the service settings."""

from __future__ import annotations

from alembic import context
from sqlalchemy import Connection

from app.db.models import Base

config = context.config
target_metadata = Base.metadata


def _run(connection: Connection) -> None:
    context.configure(connection=connection, target_metadata=target_metadata, render_as_batch=True,
                      compare_type=True)
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_offline() -> None:
    context.configure(url=config.get_main_option("sqlalchemy.url"), target_metadata=target_metadata,
                      literal_binds=True, render_as_batch=True)
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        _run(connection)
        return
    from app.db.engine import make_engine

    url = config.get_main_option("sqlalchemy.url")
    if not url:
        from app.settings import ServiceSettings

        url = ServiceSettings.load().database_url
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            if conn.dialect.name == "sqlite":
                _run_sqlite(conn)
            else:
                with conn.begin():
                    _run(conn)
    finally:
        engine.dispose()


def _run_sqlite(conn: Connection) -> None:
    """SQLite changes a table by building a new one and dropping the old (batch mode). With foreign keys on,
    that drop cascades: a downgrade that rebuilt ``measurements`` emptied ``spindle_state`` (issue 14). So
    foreign keys are off while migrating, which SQLite allows only outside a transaction, and checked after:
    a migration that leaves a dangling reference fails instead of committing it."""
    _outside_transaction(conn, "PRAGMA foreign_keys=OFF")
    try:
        with conn.begin():
            _run(conn)
            dangling = conn.exec_driver_sql("PRAGMA foreign_key_check").fetchall()
            if dangling:
                raise RuntimeError(f"migration left {len(dangling)} dangling foreign key(s), first: {dangling[0]}; "
                                   "nothing was changed")
    finally:
        _outside_transaction(conn, "PRAGMA foreign_keys=ON")


def _outside_transaction(conn: Connection, statement: str) -> None:
    """Run a statement on the driver's connection, with no BEGIN before it (app.db.engine emits one for every
    statement SQLAlchemy runs)."""
    dbapi = conn.connection.dbapi_connection
    assert dbapi is not None
    dbapi.execute(statement)


if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()
