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

from fastapi import Depends, Header, Request
from sqlalchemy.orm import Session

from app.api.errors import Problem, clock_ahead
from app.layout import Layout
from app.schemas import in_utc
from app.settings import ROLES, Settings, hash_key
from app.yarn import ahead_of_clock

WRITE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})


async def get_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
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


SettingsDep = Annotated[Settings, Depends(get_settings)]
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


def role_of(settings: Settings, key: str) -> str | None:
    digest = hash_key(key)
    role = None
    for entry in settings.api_keys:  # compare with every entry, in constant time, whatever matches
        if hmac.compare_digest(digest, entry.sha256):
            role = entry.role
    return role


def _caller(settings: Settings, x_api_key: str | None, authorization: str | None) -> Caller | None:
    key = presented_key(x_api_key, authorization)
    if key is None:
        return None
    role = role_of(settings, key)
    if role is None:
        raise Problem(401, "Unauthorized", "the API key is not valid", kind="invalid-key",
                      headers={"WWW-Authenticate": "Bearer"})
    return Caller(role)


async def require_reader(settings: SettingsDep, x_api_key: Annotated[str | None, Header()] = None,
                   authorization: Annotated[str | None, Header()] = None) -> Caller:
    caller = _caller(settings, x_api_key, authorization)
    if caller is not None:
        return caller
    if settings.public_read:
        return Caller(None)
    raise Problem(401, "Unauthorized", "an API key is required (header X-API-Key or Authorization: Bearer)",
                  kind="missing-key", headers={"WWW-Authenticate": "Bearer"})


def _require(role: str):  # type: ignore[no-untyped-def]
    async def dep(settings: SettingsDep, x_api_key: Annotated[str | None, Header()] = None,
            authorization: Annotated[str | None, Header()] = None) -> Caller:
        caller = _caller(settings, x_api_key, authorization)
        if caller is None:
            raise Problem(401, "Unauthorized", "an API key is required (header X-API-Key or Authorization: Bearer)",
                          kind="missing-key", headers={"WWW-Authenticate": "Bearer"})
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


def refuse_clock_ahead(settings: Settings, now: datetime, stamps: list[tuple[str, datetime | None]]) -> None:
    """422 ``clock-ahead`` for the first (field, time) more than YARN_MAX_CLOCK_AHEAD_S after ``now``."""
    given = [(field, t) for field, t in stamps if t is not None]
    ahead = ahead_of_clock([t for _, t in given], now, settings.max_clock_ahead_s)
    if ahead:
        field, stamp = given[ahead[0]]
        raise clock_ahead(field, stamp, now, settings.max_clock_ahead_s)
