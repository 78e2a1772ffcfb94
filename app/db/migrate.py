"""Alembic from code: upgrade, downgrade, and the check that the schema is at head."""

from __future__ import annotations

from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import Engine

# The migrations ship inside the package (issue 15): `pip install .` works from any folder.
MIGRATIONS = Path(__file__).resolve().parents[1] / "migrations"


class SchemaError(Exception):
    """The database schema is not the one this version of the service needs."""


def alembic_config(url: str) -> Config:
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return cfg


def upgrade(url: str, revision: str = "head") -> None:
    command.upgrade(alembic_config(url), revision)


def downgrade(url: str, revision: str) -> None:
    command.downgrade(alembic_config(url), revision)


def head_revision(url: str) -> str:
    head = ScriptDirectory.from_config(alembic_config(url)).get_current_head()
    assert head is not None
    return head


def current_revision(engine: Engine) -> str | None:
    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


def check_at_head(engine: Engine, url: str) -> None:
    current, head = current_revision(engine), head_revision(url)
    if current != head:
        state = "empty (no schema)" if current is None else f"at revision {current}"
        raise SchemaError(
            f"database schema is {state}, but this version needs {head}: run `yarn-margin db upgrade` "
            "or start with YARN_AUTO_UPGRADE=true"
        )
