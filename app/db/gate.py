"""The write gate of a SQLite store: one writing transaction at a time, first come first served, across the
threads of one server and the processes of several (issue 14: 8 robots posting at once got 500s, then 503s).

SQLite arbitrates writers by having each waiting one sleep and retry (up to 100 ms between tries) until the
busy timeout. That is not a queue: while two processes hand the lock back and forth, a third writer that
sleeps through every release can wait out the timeout. Here writers queue instead. Inside a process an
``asyncio.Lock`` (fair) lets one request at a time through; across processes a ``flock`` on a file beside the
database, which wakes its waiter the moment the lock is released. Each writer then waits only for the
writes ahead of it, and SQLite's own wait (BEGIN IMMEDIATE, app.db.engine) is left for writers outside the
service, such as ``yarn-margin db`` commands.

On PostgreSQL the gate is open: it takes concurrent writers itself.
"""

from __future__ import annotations

import asyncio
import fcntl
import os
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

from sqlalchemy.engine import make_url
from starlette.concurrency import run_in_threadpool


class WriteGate:
    def __init__(self, database_url: str) -> None:
        url = make_url(database_url)
        self.enabled = url.get_backend_name() == "sqlite"
        path = url.database if self.enabled else None
        self.lock_file = Path(f"{path}.writers.lock") if path and path != ":memory:" else None
        self._local = asyncio.Lock()
        self._fd: int | None = None

    @asynccontextmanager
    async def held(self) -> AsyncIterator[None]:
        if not self.enabled:
            yield
            return
        async with self._local:
            if self.lock_file is None:
                yield
                return
            if self._fd is None:
                self._fd = os.open(self.lock_file, os.O_RDWR | os.O_CREAT, 0o644)
            fd = self._fd
            await run_in_threadpool(fcntl.flock, fd, fcntl.LOCK_EX)  # blocks a pool thread, not the loop
            try:
                yield
            finally:
                fcntl.flock(fd, fcntl.LOCK_UN)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
