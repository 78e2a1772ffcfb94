"""Several robots writing to one SQLite store: N clients posting batches of readings at once.

    .venv/bin/python -m bench.sqlite_writers [--clients 8] [--batch 100] [--seconds 60] [--servers 1 2]

For each server count: a fresh SQLite file migrated to head, the example-sized layout (1,000 spindles), that
many uvicorn processes on loopback sharing the file, and the clients posting ``--batch``-reading batches
back to back, round robin over the servers, for ``--seconds``. Reports batches acknowledged, errors by
status, latency percentiles, and whether every acknowledged reading is stored (a count in the database).
The target (issue 14): 0 errors with 8 clients and 100-reading batches for a minute; acknowledged = stored.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections import Counter
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path

import httpx
from sqlalchemy import func, select

from app.db.engine import make_engine
from app.db.migrate import upgrade
from app.db.models import Measurement
from app.settings import hash_key
from bench.api_load import KEY, free_port, layout_text, spindle_ids

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class WriteLoad:
    servers: int
    clients: int
    batch: int
    seconds: float
    acknowledged_batches: int = 0
    acknowledged_readings: int = 0
    stored_readings: int = 0
    errors: Counter[str] = field(default_factory=Counter)
    latencies_s: list[float] = field(default_factory=list)

    def percentile_ms(self, q: float) -> float:
        if not self.latencies_s:
            return float("nan")
        ordered = sorted(self.latencies_s)
        return 1000.0 * ordered[min(len(ordered) - 1, int(q / 100.0 * len(ordered)))]

    def summary(self) -> str:
        errors = ", ".join(f"{k}: {v}" for k, v in sorted(self.errors.items())) or "none"
        return (f"{self.servers} server(s), {self.clients} clients x {self.batch}-reading batches, "
                f"{self.seconds:.0f} s: {self.acknowledged_batches} batches acknowledged "
                f"({self.acknowledged_batches / self.seconds:.1f}/s, {self.acknowledged_readings} readings), "
                f"errors {errors}; latency p50 {self.percentile_ms(50):.0f} ms, p99 {self.percentile_ms(99):.0f} ms, "
                f"max {self.percentile_ms(100):.0f} ms; stored {self.stored_readings} "
                f"({'= acknowledged' if self.stored_readings == self.acknowledged_readings else 'DIFFERS'})")


def start_servers(count: int, database_url: str, folder: Path) -> list[tuple[str, subprocess.Popen[bytes]]]:
    layout = folder / "layout.yaml"
    layout.write_text(layout_text())
    env = {k: v for k, v in os.environ.items() if not k.startswith("YARN_")}
    env.update({"YARN_DATABASE_URL": database_url, "YARN_LAYOUT": str(layout),
                "YARN_API_KEYS": f"writer:{hash_key(KEY)}"})
    out = []
    for i in range(count):
        port = free_port()
        log = open(folder / f"server-{i}.log", "ab")  # noqa: SIM115 - closed with the process
        proc = subprocess.Popen([sys.executable, "-m", "uvicorn", "app.main:app", "--host", "127.0.0.1", "--port",
                                 str(port), "--log-level", "warning"], env=env, stdout=log,
                                stderr=subprocess.STDOUT, cwd=str(ROOT))
        out.append((f"http://127.0.0.1:{port}", proc))
    for url, proc in out:
        deadline = time.monotonic() + 60
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"server exited: {(folder / 'server-0.log').read_text()[-2000:]}")
            try:
                if httpx.get(url + "/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError("server did not start in 60 s")
            time.sleep(0.2)
    return out


def run_writers(database_url: str, folder: Path, servers: int, clients: int, batch: int,
                seconds: float) -> WriteLoad:
    """The load itself (also used by tests/test_api_hardening.py, for a few seconds)."""
    upgrade(database_url)
    procs = start_servers(servers, database_url, folder)
    load = WriteLoad(servers, clients, batch, seconds)
    ids = spindle_ids()
    lock = threading.Lock()
    stop_at = time.monotonic() + seconds
    base = datetime.now(UTC) - timedelta(hours=1)

    def client(n: int) -> None:
        url = procs[n % len(procs)][0]
        with httpx.Client(headers={"X-API-Key": KEY}, timeout=60) as http:
            k = 0
            while time.monotonic() < stop_at:
                items = [{"client_id": f"w{n}-{k}-{i}-{uuid.uuid4().hex[:6]}",
                          "spindle_id": ids[(n * 131 + k * batch + i) % len(ids)],
                          "measured_at": (base + timedelta(seconds=k, microseconds=i)).isoformat(),
                          "radius_mm": 100.0 - (k % 50), "uncertainty_mm": 0.05} for i in range(batch)]
                start = time.perf_counter()
                try:
                    r = http.post(url + "/measurements", json={"measurements": items})
                    status = str(r.status_code)
                except httpx.HTTPError as exc:
                    status = type(exc).__name__
                elapsed = time.perf_counter() - start
                with lock:
                    load.latencies_s.append(elapsed)
                    if status == "201":
                        load.acknowledged_batches += 1
                        load.acknowledged_readings += batch
                    else:
                        load.errors[status] += 1
                k += 1

    threads = [threading.Thread(target=client, args=(n,)) for n in range(clients)]
    try:
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        for _url, proc in procs:
            proc.terminate()
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
    engine = make_engine(database_url)
    try:
        with engine.connect() as conn:
            load.stored_readings = int(conn.scalar(select(func.count()).select_from(Measurement)) or 0)
    finally:
        engine.dispose()
    return load


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--clients", type=int, default=8)
    parser.add_argument("--batch", type=int, default=100)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--servers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    print(f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, {platform.node()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}")
    failed = False
    for count in args.servers:
        with tempfile.TemporaryDirectory() as tmp:
            load = run_writers(f"sqlite:///{Path(tmp) / 'writers.db'}", Path(tmp), count, args.clients, args.batch,
                               args.seconds)
        print(load.summary(), flush=True)
        failed |= bool(load.errors) or load.stored_readings != load.acknowledged_readings
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
