"""Load on the MES read: GET /spindles/{id}/margin with 1,000 spindles and a large history.

    .venv/bin/python -m bench.api_load [--measurements 10000 1000000] [--seconds 20] [--database-url URL]

For each history size: a fresh database (SQLite file by default) migrated to head, 1,000 spindles (25 rows x
10 looms x 4 positions), the history bulk-inserted with the latest state per spindle; a real uvicorn process
on loopback; measurements posted at 10/s through POST /measurements for the whole run; and wrk (Debian
package `wrk`) with 32 connections requesting random spindles' margins. Prints requests/s and latency
percentiles per size, and the ratio of p99 at the largest size to the smallest.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import threading
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path

import httpx
from sqlalchemy import insert

from app.db.engine import make_engine
from app.db.migrate import upgrade
from app.db.models import Machine, Measurement, Spindle
from app.settings import hash_key

ROWS, LOOMS, POSITIONS = 25, 10, 4


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
KEY = "bench-writer"


def layout_text() -> str:
    lines = ["defaults: {bobbin_type: cotton}",
             "bobbin_types:",
             "  cotton: {core_radius_mm: 19, full_radius_mm: 110, package_height_mm: 150, tex: 20,"
             " density_g_cm3: 0.45}",
             "machines:"]
    for r in range(1, ROWS + 1):
        for c in range(1, LOOMS + 1):
            lines.append(f"  - {{id: R{r:02d}-{c:02d}, row: {r}, column: {c}, spindles: "
                         "[{position: 1}, {position: 2}, {position: 3}, {position: 4}]}")
    return "\n".join(lines) + "\n"


def spindle_ids() -> list[str]:
    return [f"R{r:02d}-{c:02d}-{p}" for r in range(1, ROWS + 1) for c in range(1, LOOMS + 1)
            for p in range(1, POSITIONS + 1)]


def populate(url: str, count: int) -> None:
    upgrade(url)
    engine = make_engine(url)
    ids = spindle_ids()
    start = datetime(2026, 1, 1, tzinfo=UTC)
    with engine.begin() as conn:
        conn.execute(insert(Machine), [{"id": f"R{r:02d}-{c:02d}", "row": r, "column": c}
                                       for r in range(1, ROWS + 1) for c in range(1, LOOMS + 1)])
        conn.execute(insert(Spindle), [{"id": s, "machine_id": s.rsplit("-", 1)[0], "creel_position": int(s[-1]),
                                        "bobbin_type": "cotton", "active": True} for s in ids])
    per = count // len(ids)
    batch: list[dict[str, object]] = []
    n = 0
    with engine.begin() as conn:
        for k in range(per):
            at = start + timedelta(minutes=5 * k)
            for s in ids:
                n += 1
                batch.append({"client_id": f"h-{n}", "spindle_id": s, "measured_at": at, "received_at": at,
                              "radius_mm": 110.0 - 80.0 * k / per, "core_radius_mm": 19.0, "core_source": "measured",
                              "margin_mm": 91.0 - 80.0 * k / per, "uncertainty_mm": 0.05, "distance_mm": 600.0,
                              "flags": [], "method": "geometric", "source": "patrol", "camera_id": None,
                              "station": None})
                if len(batch) == 20000:
                    conn.execute(insert(Measurement), batch)
                    batch = []
        if batch:
            conn.execute(insert(Measurement), batch)
        last = start + timedelta(minutes=5 * (per - 1))
        conn.exec_driver_sql(
            "INSERT INTO spindle_state (spindle_id, measurement_id, measured_at, radius_mm, core_radius_mm, "
            "core_source, margin_mm, uncertainty_mm, distance_mm, flags, method, source) "
            "SELECT spindle_id, id, measured_at, radius_mm, core_radius_mm, core_source, margin_mm, uncertainty_mm, "
            "distance_mm, flags, method, source FROM measurements WHERE measured_at = ?"
            if url.startswith("sqlite") else
            "INSERT INTO spindle_state (spindle_id, measurement_id, measured_at, radius_mm, core_radius_mm, "
            "core_source, margin_mm, uncertainty_mm, distance_mm, flags, method, source) "
            "SELECT spindle_id, id, measured_at, radius_mm, core_radius_mm, core_source, margin_mm, uncertainty_mm, "
            "distance_mm, flags, method, source FROM measurements WHERE measured_at = %s", (last,))
    engine.dispose()


def poster(url: str, stop: threading.Event, counts: dict[str, int]) -> None:
    """Posts one measurement every 0.1 s, each from its own thread, so the rate holds whatever the latency."""
    ids = spindle_ids()
    lock = threading.Lock()
    client = httpx.Client(base_url=url, headers={"X-API-Key": KEY}, timeout=10)  # thread-safe, pooled

    def post(k: int) -> None:
        body = {"measurements": [{"client_id": f"live-{time.time_ns()}-{k}", "spindle_id": ids[k % len(ids)],
                                  "measured_at": datetime.now(UTC).isoformat(), "radius_mm": 60.0,
                                  "uncertainty_mm": 0.05}]}
        try:
            ok = client.post("/measurements", json=body).status_code == 201
        except httpx.HTTPError:
            ok = False
        with lock:
            counts["ok" if ok else "failed"] += 1

    k = 0
    next_t = time.monotonic()
    threads = []
    while not stop.is_set():
        k += 1
        t = threading.Thread(target=post, args=(k,), daemon=True)
        t.start()
        threads.append(t)
        next_t += 0.1
        time.sleep(max(0.0, next_t - time.monotonic()))
    for t in threads:
        t.join(10)
    client.close()


LUA = """
math.randomseed(os.time())
ids = {%s}
request = function()
  return wrk.format("GET", "/spindles/" .. ids[math.random(#ids)] .. "/margin")
end
"""


def run_size(count: int, seconds: int, db_url: str | None, folder: Path, workers: int) -> dict[str, object]:
    url = db_url or f"sqlite:///{folder / f'load-{count}.db'}"
    t0 = time.perf_counter()
    populate(url, count)
    fill_s = time.perf_counter() - t0
    (folder / "layout.yaml").write_text(layout_text())
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("YARN_")}
    env.update({"YARN_DATABASE_URL": url, "YARN_LAYOUT": str(folder / "layout.yaml"), "YARN_PUBLIC_READ": "true",
                "YARN_API_KEYS": f"writer:{hash_key(KEY)}"})
    server = subprocess.Popen([sys.executable, "-m", "uvicorn", "app.main:app", "--host", "127.0.0.1", "--port",
                               str(port), "--log-level", "warning", "--no-access-log", "--workers", str(workers)],
                              env=env)
    base = f"http://127.0.0.1:{port}"
    try:
        for _ in range(120):
            try:
                if httpx.get(base + "/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.25)
        script = folder / "margin.lua"
        script.write_text(LUA % ", ".join(f'"{s}"' for s in spindle_ids()))
        stop, counts = threading.Event(), {"ok": 0, "failed": 0}
        post = threading.Thread(target=poster, args=(base, stop, counts), daemon=True)
        post.start()
        out = subprocess.run(["wrk", "-t1", "-c32", f"-d{seconds}s", "--latency", "-s", str(script), base],
                             capture_output=True, text=True, check=True).stdout
        stop.set()
        post.join(5)
    finally:
        server.terminate()
        server.wait(10)
    rps = float(re.search(r"Requests/sec:\s+([\d.]+)", out).group(1))  # type: ignore[union-attr]
    lat = {p: _ms(re.search(rf"\s{p}%\s+([\d.]+\w+)", out).group(1)) for p in ("50", "90", "99")}  # type: ignore[union-attr]
    non2xx = re.search(r"Non-2xx or 3xx responses: (\d+)", out)
    return {"measurements": count, "fill_s": round(fill_s, 1), "requests_per_s": rps, "latency_ms": lat,
            "non_2xx": int(non2xx.group(1)) if non2xx else 0, "posted_ok": counts["ok"],
            "posted_failed": counts["failed"], "posts_per_s": round(counts["ok"] / seconds, 1)}


def _ms(text: str) -> float:
    value, unit = re.match(r"([\d.]+)(\w+)", text).groups()  # type: ignore[union-attr]
    return float(value) * {"us": 0.001, "ms": 1.0, "s": 1000.0}[unit]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--measurements", type=int, nargs="+", default=[10_000, 1_000_000])
    parser.add_argument("--seconds", type=int, default=20)
    parser.add_argument("--database-url", default=None, help="an empty database to use instead of SQLite files")
    parser.add_argument("--workers", type=int, default=2, help="uvicorn worker processes")
    args = parser.parse_args()
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for count in args.measurements:
            res = run_size(count, args.seconds, args.database_url, Path(tmp), args.workers)
            print(json.dumps(res), flush=True)
            results.append(res)
    p99 = [r["latency_ms"]["99"] for r in results]  # type: ignore[index]
    print(json.dumps({"date": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()}, {os.cpu_count()} cores",
                      "workers": args.workers,
                      "p99_ratio_largest_to_smallest": round(p99[-1] / p99[0], 2)}))


if __name__ == "__main__":
    main()
