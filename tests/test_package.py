"""The package installs as a package (issue 15, item 6): its Alembic migrations and the example shop ship
inside it, so a plain (not editable) install works from any folder. Built as a wheel here, installed into a
folder of its own, and run from an empty folder elsewhere."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import httpx

from tests.conftest import ROOT, free_port


def test_a_plain_install_upgrades_the_database_and_serves_the_demo(tmp_path: Path) -> None:
    wheels = tmp_path / "wheels"
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                            str(wheels), str(ROOT)], capture_output=True, text=True, timeout=300)
    assert built.returncode == 0, built.stderr[-2000:]
    wheel = next(wheels.glob("yarn_margin-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "app/migrations/env.py" in names and "app/examples/layout.yaml" in names
    assert {"app/ui/templates/shop.html", "app/ui/static/shop.js", "app/ui/static/ui.css"} <= names
    assert any(n.startswith("app/migrations/versions/0006") for n in names)
    site = tmp_path / "site"
    installed = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site),
                                str(wheel)], capture_output=True, text=True, timeout=300)
    assert installed.returncode == 0, installed.stderr[-2000:]
    empty = tmp_path / "elsewhere"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("YARN_")}
    env["PYTHONPATH"] = str(site)  # ahead of the checkout's editable install
    where = subprocess.run([sys.executable, "-c", "import app; print(app.__file__)"], cwd=empty, env=env,
                           capture_output=True, text=True, timeout=60)
    assert where.stdout.strip().startswith(str(site)), where.stdout
    env["YARN_DATABASE_URL"] = f"sqlite:///{empty / 'shop.db'}"
    up = subprocess.run([sys.executable, "-m", "app.cli", "db", "upgrade"], cwd=empty, env=env, capture_output=True,
                        text=True, timeout=120)
    assert up.returncode == 0 and "(head 0006)" in up.stdout, up.stdout + up.stderr
    del env["YARN_DATABASE_URL"]
    port = free_port()
    log = open(tmp_path / "demo.log", "wb")  # noqa: SIM115 - closed with the process
    # Two server processes: what the CLI decided for the demo (the layout, open reads, the worker's fresh
    # key) must reach both, though neither reads it from the environment (issue 15: nothing writes os.environ).
    demo = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--demo", "--workers", "2",
                             "--port", str(port)], cwd=empty, env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 90
        while True:
            assert demo.poll() is None, (tmp_path / "demo.log").read_text()[-3000:]
            try:
                r = httpx.get(f"http://127.0.0.1:{port}/spindles?limit=1", timeout=2)
                if r.status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline, (tmp_path / "demo.log").read_text()[-3000:]
            time.sleep(0.5)
        assert r.json()["total"] == 288  # the example shop, from inside the package
        page = httpx.get(f"http://127.0.0.1:{port}/ui", timeout=5)
        assert page.status_code == 200 and "shop.js" in page.text  # the pages ship inside it too
        assert httpx.get(f"http://127.0.0.1:{port}/ui/static/shop.js", timeout=5).status_code == 200
        assert (empty / "data" / "yarn-margin.db").is_file()
        while (out := (tmp_path / "demo.log").read_text()).count("Started server process") < 2:
            # The first process to finish starting answers; the second may still be importing.
            assert time.monotonic() < deadline, out[-3000:]
            time.sleep(0.5)
        assert out.count("Started server process") == 2 and "died" not in out, out[-3000:]
        key = out.split("writer key for POST requests (X-API-Key): ", 1)[1].split()[0]
        for _ in range(8):  # new connections, spread over both processes: each knows the key (422, not 401)
            r = httpx.post(f"http://127.0.0.1:{port}/measurements", json={}, headers={"X-API-Key": key}, timeout=5)
            assert r.status_code == 422, r.text
    finally:
        demo.send_signal(signal.SIGTERM)
        demo.wait(timeout=60)
        log.close()
