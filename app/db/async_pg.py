"""A few asynchronous PostgreSQL connections for the one read that runs on the event loop: the polled MES
margin read (issue 14, bench/api_load.py).

psycopg 3 speaks asyncio natively, so this needs neither SQLAlchemy's asyncio layer (and its greenlet)
nor a thread per request: while one read waits for the server, the loop serves other requests. The
statement is SQLAlchemy's own (``store.MARGIN_INPUTS``), compiled once for PostgreSQL; psycopg prepares it
on the server after a few executions. A connection that fails is dropped and the next read opens a new one.
"""

from __future__ import annotations

import asyncio
from types import SimpleNamespace
from typing import Any

import psycopg
from sqlalchemy import Select
from sqlalchemy.dialects import postgresql
from sqlalchemy.engine import make_url


class AsyncReadPool:
    def __init__(self, database_url: str, statement: Select[Any], size: int = 4) -> None:
        url = make_url(database_url).set(drivername="postgresql")
        self._dsn = url.render_as_string(hide_password=False)
        self._sql = str(statement.compile(dialect=postgresql.dialect(paramstyle="pyformat")))
        self._slots = asyncio.Semaphore(size)
        self._idle: list[psycopg.AsyncConnection[Any]] = []

    async def fetch_one(self, params: dict[str, object]) -> SimpleNamespace | None:
        """The statement's first row with its columns as attributes, or None. psycopg.Error on failure."""
        async with self._slots:
            conn = self._idle.pop() if self._idle else await psycopg.AsyncConnection.connect(
                self._dsn, autocommit=True, connect_timeout=5)
            try:
                cur = await conn.execute(self._sql, params)
                row = await cur.fetchone()
                names = [d.name for d in cur.description or ()]
            except BaseException:
                await conn.close()
                raise
            self._idle.append(conn)
        return None if row is None else SimpleNamespace(**dict(zip(names, row, strict=True)))

    async def close(self) -> None:
        while self._idle:
            await self._idle.pop().close()
