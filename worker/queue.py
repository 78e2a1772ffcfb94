"""A durable outbound queue: measurements wait here until the API has them, across crashes and power cuts.

One SQLite file in WAL mode with ``synchronous=FULL``: an item acknowledged by ``put`` is on disk, a
crash or ``kill -9`` loses nothing acknowledged, and delivery is in order. Items carry the measurement's
``client_id``; putting the same id twice keeps one, so the API's own idempotency and this queue together
give exactly-once storage.
"""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path
from typing import Any


class DurableQueue:
    def __init__(self, path: str | Path) -> None:
        path = Path(path)
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(str(path), timeout=10, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")  # durable at commit: survives a power cut
        self._db.execute(
            "CREATE TABLE IF NOT EXISTS outbox (seq INTEGER PRIMARY KEY AUTOINCREMENT, client_id TEXT UNIQUE NOT NULL,"
            " payload TEXT NOT NULL, enqueued_at REAL NOT NULL)"
        )
        self._db.execute(
            "CREATE TABLE IF NOT EXISTS rejected (seq INTEGER PRIMARY KEY, client_id TEXT NOT NULL,"
            " payload TEXT NOT NULL, enqueued_at REAL NOT NULL, rejected_at REAL NOT NULL, reason TEXT NOT NULL)"
        )

    def put(self, client_id: str, payload: dict[str, Any]) -> bool:
        """Enqueue; False when this client_id is already queued (nothing added)."""
        cur = self._db.execute("INSERT OR IGNORE INTO outbox (client_id, payload, enqueued_at) VALUES (?, ?, ?)",
                               (client_id, json.dumps(payload), time.time()))
        return cur.rowcount == 1

    def peek(self, limit: int = 100) -> list[tuple[int, str, dict[str, Any]]]:
        """The oldest items, in order, without removing them: (seq, client_id, payload)."""
        rows = self._db.execute("SELECT seq, client_id, payload FROM outbox ORDER BY seq LIMIT ?", (limit,))
        return [(int(seq), str(cid), json.loads(payload)) for seq, cid, payload in rows]

    def ack(self, seqs: list[int]) -> None:
        """Remove delivered items (after the API confirmed them)."""
        if seqs:
            self._db.executemany("DELETE FROM outbox WHERE seq = ?", [(s,) for s in seqs])

    def reject(self, seq: int, reason: str) -> None:
        """Move an item the API refuses for good (e.g. an unknown spindle) aside, with the reason, so the
        items behind it are delivered; an operator can inspect the ``rejected`` table."""
        with self._db:
            self._db.execute("BEGIN")
            self._db.execute("INSERT INTO rejected SELECT seq, client_id, payload, enqueued_at, ?, ? FROM outbox"
                             " WHERE seq = ?", (time.time(), reason, seq))
            self._db.execute("DELETE FROM outbox WHERE seq = ?", (seq,))

    def rejected(self) -> list[tuple[str, str]]:
        """(client_id, reason) of the refused items, oldest first."""
        return [(str(c), str(r)) for c, r in self._db.execute("SELECT client_id, reason FROM rejected ORDER BY seq")]

    def __len__(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM outbox").fetchone()[0])

    def close(self) -> None:
        self._db.close()
