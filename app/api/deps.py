"""Dependencies of the routes, as ``Annotated`` aliases: the session, the settings, the layout, and auth.

They are ``async def`` although none of them awaits anything: FastAPI runs every plain ``def`` dependency
in its thread pool, and for the polled margin read those hops (one per dependency) cost more than the
query itself. None of them blocks: opening a Session does not touch the database until it is used.
"""

from __future__ import annotations

import hmac
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass
from datetime import datetime
from typing import Annotated

import psycopg
from fastapi import Depends, Header, Request
from sqlalchemy import Engine
from sqlalchemy.orm import Session

from app.api.errors import Problem, clock_ahead
from app.contract import in_utc
from app.core.forecast import Filter
from app.core.views import StateView
from app.core.yarn import ahead_of_clock
from app.db.async_pg import AsyncReadPool
from app.db.engine import SQLITE_LOOP_READ_TIMEOUT_MS, make_engine
from app.layout import Layout
from app.settings import ROLES, ServiceSettings, hash_key
from app.store import MARGIN_INPUTS, margin_inputs, margin_inputs_of

WRITE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})


async def get_settings(request: Request) -> ServiceSettings:
    settings: ServiceSettings = request.app.state.settings
    return settings


async def get_session(request: Request) -> AsyncIterator[Session]:
    """A session for the request; for one that writes, a write session (``write_session``)."""
    if request.method in WRITE_METHODS:
        async with write_session(request) as session:
            yield session
        return
    session = request.app.state.sessionmaker()
    try:
        yield session
    finally:
        session.close()  # returns the connection to the pool; the work happened in the endpoint


@asynccontextmanager
async def write_session(request: Request) -> AsyncIterator[Session]:
    """A session whose transactions take SQLite's write lock first (``app.db.engine``), entered through the
    write gate (``app.db.gate``): on SQLite one writing request at a time, in the order they came, across
    server processes too. On PostgreSQL the gate is open."""
    state = request.app.state
    async with state.write_gate.held():
        session = state.write_sessionmaker()
        try:
            yield session
        finally:
            session.close()


async def get_layout(request: Request) -> Layout:
    layout: Layout | None = request.app.state.layout
    if layout is None:
        raise Problem(503, "Service unavailable", "no shop layout is loaded: set YARN_LAYOUT", kind="no-layout")
    return layout


def require_spindle(layout: Layout, spindle_id: str) -> None:
    """404 for a spindle the layout does not know."""
    if spindle_id not in layout.spindles:
        raise Problem(404, "Not found", f"unknown spindle {spindle_id!r}", field="spindle_id", kind="unknown-spindle")


class LoopReader:
    """The polled margin read for an ``async`` route, done where it costs least and cannot stall the loop
    (issue 14, bench/api_load.py).

    - SQLite: right on the event loop, with an engine of its own. The read is a primary-key lookup in a
      local file that in WAL mode never waits for writers; a thread-pool hop per request cost more than the
      read and, with the GIL handed between the loop and the pool, tripled the tail (p99 78 ms against 24 ms
      on the loop at 2,500 requests/s). That engine's busy timeout (SQLITE_LOOP_READ_TIMEOUT_MS, 50 ms)
      bounds the rare wait such a read can have; past it the answer is a 503.
    - PostgreSQL: a network round trip that a slow server could stretch, so never a blocking call on the
      loop: asynchronous psycopg connections (``app.db.async_pg``)."""

    def __init__(self, engine: Engine | None, pool: AsyncReadPool | None) -> None:
        self.engine, self.pool = engine, pool

    @classmethod
    def create(cls, engine: Engine, url: str) -> LoopReader:
        if engine.dialect.name == "sqlite":
            return cls(make_engine(url, busy_timeout_ms=SQLITE_LOOP_READ_TIMEOUT_MS, pool_size=2), None)
        return cls(None, AsyncReadPool(url, MARGIN_INPUTS))

    async def margin_inputs(self, spindle_id: str) -> tuple[StateView | None, Filter | None]:
        if self.pool is not None:
            try:
                row = await self.pool.fetch_one({"spindle_id": spindle_id})
            except psycopg.OperationalError as exc:
                raise Problem(503, "Service unavailable", "the database is unavailable; retry shortly",
                              headers={"Retry-After": "10"}, kind="database-unavailable") from exc
            return margin_inputs_of(row)
        assert self.engine is not None
        with Session(self.engine) as session:
            return margin_inputs(session, spindle_id)

    async def close(self) -> None:
        if self.engine is not None:
            self.engine.dispose()
        if self.pool is not None:
            await self.pool.close()


async def get_loop_reader(request: Request) -> LoopReader:
    reader: LoopReader = request.app.state.loop_reader
    return reader


SettingsDep = Annotated[ServiceSettings, Depends(get_settings)]
LoopReaderDep = Annotated[LoopReader, Depends(get_loop_reader)]
SessionDep = Annotated[Session, Depends(get_session)]
LayoutDep = Annotated[Layout, Depends(get_layout)]


@dataclass(frozen=True)
class Caller:
    role: str | None  # None: an anonymous reader (YARN_PUBLIC_READ)


def presented_key(x_api_key: str | None, authorization: str | None) -> str | None:
    if x_api_key:
        return x_api_key
    if authorization and authorization.lower().startswith("bearer "):
        return authorization[7:].strip() or None
    return None


def missing_key() -> Problem:
    return Problem(401, "Unauthorized", "an API key is required (header X-API-Key or Authorization: Bearer)",
                   kind="missing-key", headers={"WWW-Authenticate": "Bearer"})


def invalid_key() -> Problem:
    return Problem(401, "Unauthorized", "the API key is not valid", kind="invalid-key",
                   headers={"WWW-Authenticate": "Bearer"})


def role_of(settings: ServiceSettings, key: str) -> str | None:
    digest = hash_key(key)
    role = None
    for entry in settings.api_keys:  # compare with every entry, in constant time, whatever matches
        if hmac.compare_digest(digest, entry.sha256):
            role = entry.role
    return role


def _caller(settings: ServiceSettings, x_api_key: str | None, authorization: str | None) -> Caller | None:
    key = presented_key(x_api_key, authorization)
    if key is None:
        return None
    role = role_of(settings, key)
    if role is None:
        raise invalid_key()
    return Caller(role)


async def require_reader(settings: SettingsDep, x_api_key: Annotated[str | None, Header()] = None,
                   authorization: Annotated[str | None, Header()] = None) -> Caller:
    caller = _caller(settings, x_api_key, authorization)
    if caller is not None:
        return caller
    if settings.public_read:
        return Caller(None)
    raise missing_key()


def _require(role: str):  # type: ignore[no-untyped-def]
    async def dep(settings: SettingsDep, x_api_key: Annotated[str | None, Header()] = None,
            authorization: Annotated[str | None, Header()] = None) -> Caller:
        caller = _caller(settings, x_api_key, authorization)
        if caller is None:
            raise missing_key()
        allowed = set(ROLES[ROLES.index(role):])  # a role may do what every role before it may
        if caller.role not in allowed:
            raise Problem(403, "Forbidden", f"this needs the {role} role; the key has {caller.role}",
                          kind="wrong-role")
        return caller

    return dep


Reader = Annotated[Caller, Depends(require_reader)]
Writer = Annotated[Caller, Depends(_require("writer"))]
Admin = Annotated[Caller, Depends(_require("admin"))]


def query_time(name: str, value: datetime | None) -> datetime | None:
    """A time query parameter, which must carry a time zone, in UTC (422 naming it otherwise)."""
    if value is None:
        return None
    if value.tzinfo is None:
        raise Problem(422, "Invalid request", f"{name} must carry a time zone (e.g. 2026-12-13T08:00:00Z)",
                      field=name, kind="invalid-request")
    try:
        return in_utc(value)
    except ValueError as exc:
        raise Problem(422, "Invalid request", f"{name} {exc}", field=name, kind="invalid-request") from None


def refuse_clock_ahead(settings: ServiceSettings, now: datetime, stamps: list[tuple[str, datetime | None]]) -> None:
    """422 ``clock-ahead`` for the first (field, time) more than YARN_MAX_CLOCK_AHEAD_S after ``now``."""
    given = [(field, t) for field, t in stamps if t is not None]
    ahead = ahead_of_clock([t for _, t in given], now, settings.max_clock_ahead_s)
    if ahead:
        field, stamp = given[ahead[0]]
        raise clock_ahead(field, stamp, now, settings.max_clock_ahead_s)
