"""Delivery to the API: the durable queue drained in order, in batches, and the worker's heartbeat.

Runs in its own thread with its own connection to the queue file. A batch leaves the queue only after
the API confirmed it (201, or 200 when every item was stored before), so a crash at any point loses
nothing; the API's idempotency by ``client_id`` makes the retry of a batch whose answer was lost store
nothing twice. While the API is unreachable or busy (connection errors, 5xx, 429) the sender backs off
exponentially up to 30 s. A batch the API refuses outright (4xx) is retried item by item; an item it
still refuses is moved to the queue's ``rejected`` table with the reason and logged: one bad item must
not block the shop's readings behind it.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx

from worker.queue import DurableQueue
from worker.watchdog import Policy, should_report

log = logging.getLogger("yarn_margin.sender")

BATCH = 100
BACKOFF_MAX_S = 30.0


class Sender:
    def __init__(self, api_url: str, api_key: str | None, worker_id: str, queue_path: Path,
                 heartbeat: Callable[[], dict[str, Any]] | None = None, policy: Policy | None = None,
                 timeout_s: float = 10.0) -> None:
        self.worker_id = worker_id
        self.queue_path = queue_path
        self.heartbeat = heartbeat  # what to report; the worker that owns this sender sets it
        self.policy = policy or Policy()
        headers = {"X-API-Key": api_key} if api_key else {}
        self._client = httpx.Client(base_url=api_url.rstrip("/"), headers=headers, timeout=timeout_s)
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sender", daemon=True)
        self.api_state = "unknown"
        self.api_problem: str | None = None
        self.delivered = 0
        self.rejected = 0
        self._backoff_s = 0.0
        self._next_try = 0.0
        self._last_beat_at: float | None = None
        self._last_beat_state: str | None = None
        self.queue_length = 0
        self._flush_deadline = float("inf")

    def start(self) -> None:
        if self.heartbeat is None:
            raise RuntimeError("Sender.heartbeat is not set: nothing to report to the API")
        self._thread.start()

    def wake(self) -> None:
        self._wake.set()

    def stop(self, flush_s: float) -> int:
        """Stop after delivering what can be delivered within ``flush_s``; returns what is still queued."""
        deadline = time.time() + flush_s
        self._flush_deadline = deadline
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=flush_s + 15)
        self._client.close()
        return self.queue_length

    # ---------------------------------------------------------------------------------------------
    def _run(self) -> None:
        queue = DurableQueue(self.queue_path)
        try:
            self.queue_length = len(queue)
            while True:
                stopping = self._stop.is_set()
                if stopping and time.time() >= self._flush_deadline:
                    break
                if time.time() >= self._next_try:
                    self._deliver(queue)
                    self.queue_length = len(queue)
                if stopping and self.queue_length == 0:
                    break
                self._beat(time.time())
                if self.queue_length and time.time() >= self._next_try:
                    continue  # more to send right away
                wait = min(1.0, max(self._next_try - time.time(), 0.05)) if self.queue_length else 1.0
                self._wake.wait(timeout=wait)
                self._wake.clear()
            self._beat(time.time(), final=True)
        except Exception:  # never die silently: the worker's heartbeat would stop without a word
            log.exception("sender thread failed")
            raise
        finally:
            queue.close()

    def _deliver(self, queue: DurableQueue) -> None:
        """Send the oldest batch; on a refusal, find and set aside the item(s) the API will never take."""
        items = queue.peek(BATCH)
        if not items:
            return
        status, detail = self._post([p for _, _, p in items])
        if status in (200, 201):
            queue.ack([seq for seq, _, _ in items])
            self.delivered += len(items)
            self._ok()
            return
        if not _refused_for_good(status):
            self._failed(status, detail)
            return
        for seq, cid, payload in items:
            one, why = self._post([payload])
            if one in (200, 201):
                queue.ack([seq])
                self.delivered += 1
            elif _refused_for_good(one):
                queue.reject(seq, f"HTTP {one}: {why}")
                self.rejected += 1
                log.error("the API refused measurement %s (%s): %s; kept in %s table 'rejected'",
                          cid, payload.get("spindle_id"), why, self.queue_path)
            else:
                self._failed(one, why)
                return
        self._ok()

    def _post(self, payloads: list[dict[str, Any]]) -> tuple[int | None, str]:
        try:
            resp = self._client.post("/measurements", json={"measurements": payloads})
        except httpx.HTTPError as exc:
            return None, f"{type(exc).__name__}: {exc}"
        if resp.status_code in (200, 201):
            return resp.status_code, ""
        try:
            body = resp.json()
            detail = str(body.get("detail") or body)
        except ValueError:
            detail = resp.text[:200]
        return resp.status_code, detail

    def _ok(self) -> None:
        if self.api_state != "ok":
            log.info("API %s reachable; delivering the queue", self._client.base_url)
        self.api_state, self.api_problem, self._backoff_s, self._next_try = "ok", None, 0.0, 0.0

    def _failed(self, status: int | None, detail: str) -> None:
        self._backoff_s = min(max(self._backoff_s * 2, 0.5), BACKOFF_MAX_S)
        self._next_try = time.time() + self._backoff_s
        if status in (401, 403):
            problem = f"the API refused the worker's key (HTTP {status}): set YARN_WORKER_KEY to a writer key"
        elif status is None:
            problem = f"API unreachable ({detail})"
        else:
            problem = f"API answered HTTP {status}: {detail}"
        if problem != self.api_problem:
            log.warning("%s; measurements stay queued in %s, next try in %.1f s", problem, self.queue_path,
                        self._backoff_s)
        self.api_state, self.api_problem = "unreachable" if status is None else "refusing", problem

    def _beat(self, now: float, final: bool = False) -> None:
        assert self.heartbeat is not None  # start() checked it
        body = self.heartbeat()
        state = str(body.get("camera_state"))
        if not final and not should_report(self._last_beat_state, state, self._last_beat_at, now, self.policy):
            return
        body["queue_length"] = self.queue_length
        try:
            resp = self._client.post(f"/workers/{self.worker_id}/heartbeat", json=body)
        except httpx.HTTPError:
            return  # the queue's own failure handling reports an unreachable API
        if resp.status_code == 200:
            self._last_beat_at, self._last_beat_state = now, state
        else:
            log.warning("heartbeat refused: HTTP %s %s", resp.status_code, resp.text[:200])
            self._last_beat_at = now  # do not hammer a refusing API every loop


def _refused_for_good(status: int | None) -> bool:
    """A 4xx that retrying cannot change (not a missing key, a timeout or a rate limit)."""
    return status is not None and 400 <= status < 500 and status not in (401, 403, 408, 429)
