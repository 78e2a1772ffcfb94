"""How long a new user waits: `yarn-margin serve --demo` from start until the dashboard shows measured
spindles and the worker's heartbeat (issue 4: "within a minute").

    .venv/bin/python -m bench.demo_start [--runs 3]

Each run starts the README's first command in a fresh folder (so it creates its SQLite database and
renders the simulated shop from nothing) on a free loopback port and polls GET /dashboard every 0.3 s.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def one_run(limit_s: float) -> dict[str, float | None]:
    """Seconds to the API answering, to the first heartbeat and to two measured spindles (None: not by
    ``limit_s``)."""
    port = _free_port()
    url = f"http://127.0.0.1:{port}"
    env = {k: v for k, v in os.environ.items() if not k.startswith("YARN_")}
    with tempfile.TemporaryDirectory() as folder:
        log = open(Path(folder) / "demo.log", "wb")  # noqa: SIM115
        t0 = time.monotonic()
        proc = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--demo", "--port", str(port)],
                                cwd=folder, env=env, stdout=log, stderr=subprocess.STDOUT)
        seen: dict[str, float | None] = {"api": None, "heartbeat": None, "two_measured": None}
        try:
            while time.monotonic() - t0 < limit_s and seen["two_measured"] is None:
                try:
                    d = httpx.get(url + "/dashboard", timeout=5).json()
                except (httpx.HTTPError, ValueError):
                    time.sleep(0.3)
                    continue
                now = round(time.monotonic() - t0, 1)
                seen["api"] = seen["api"] or now
                if d["workers"] and seen["heartbeat"] is None:
                    seen["heartbeat"] = now
                if sum(n for k, n in d["counts"].items() if k != "unknown") >= 2:
                    seen["two_measured"] = now
                time.sleep(0.3)
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=60)
            log.close()
    return seen


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--limit-s", type=float, default=300.0)
    args = parser.parse_args()
    runs = [one_run(args.limit_s) for _ in range(args.runs)]
    for r in runs:
        print(json.dumps(r), flush=True)
    done = [r["two_measured"] for r in runs if r["two_measured"] is not None]
    print(json.dumps({"date": time.strftime("%Y-%m-%d"), "machine": platform.machine(), "runs": len(runs),
                      "median_s_to_two_measured": statistics.median(done) if done else None,
                      "max_s": max(done) if done else None, "not_by_limit": len(runs) - len(done)}))


if __name__ == "__main__":
    main()
