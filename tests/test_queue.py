"""The durable outbound queue: order, idempotency, and survival of a kill -9 (a real process, a real file)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.conftest import ROOT
from worker.queue import DurableQueue


def test_order_idempotency_and_ack(tmp_path: Path) -> None:
    q = DurableQueue(tmp_path / "q.db")
    assert q.put("a", {"n": 1}) and q.put("b", {"n": 2}) and not q.put("a", {"n": 99})
    assert [(cid, p) for _, cid, p in q.peek()] == [("a", {"n": 1}), ("b", {"n": 2})]
    q.ack([q.peek(1)[0][0]])
    assert len(q) == 1 and q.peek()[0][1] == "b"
    q.close()
    again = DurableQueue(tmp_path / "q.db")  # reopened: still there
    assert len(again) == 1
    again.close()


def test_kill_9_loses_nothing_acknowledged(tmp_path: Path) -> None:
    path = tmp_path / "crash.db"
    progress = tmp_path / "progress"
    # After each put() returns, the script records i atomically (write, then rename over the old record).
    tmp = str(progress) + ".tmp"
    script = (
        "import os; from worker.queue import DurableQueue\n"
        f"q = DurableQueue({str(path)!r})\n"
        "for i in range(100000):\n"
        "    q.put(f'm-{i}', {'i': i})\n"
        f"    open({tmp!r}, 'w').write(str(i))\n"
        f"    os.replace({tmp!r}, {str(progress)!r})\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=str(ROOT), env={**os.environ, "PYTHONPATH": str(ROOT)})
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if progress.exists() and int(progress.read_text()) > 200:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    acknowledged = int(progress.read_text())  # put() had returned for every i up to this one
    q = DurableQueue(path)
    items = q.peek(limit=1_000_000)
    ids = [p["i"] for _, _, p in items]
    assert ids == list(range(len(ids))), "in order, no gaps, no duplicates"
    assert len(ids) >= acknowledged + 1
    q.close()
