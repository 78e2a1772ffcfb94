"""The pages for people (issue 16): how big the shop page is and how fast it renders in headless Chromium
for the example shop (288 spindles, a day of patrol readings each), and what the annotated picture adds to
an ad-hoc measurement. Optionally writes the screenshots in docs/.

    .venv/bin/python -m bench.ui_pages [--loads 10] [--measures 8] [--screenshots docs]

Targets: the shop page under 200 KB and rendered in under 1 s; an annotated measurement back in under
1 s plus the measurement time. Needs Debian's chromium and chromium-driver.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime, timedelta
from importlib import resources
from pathlib import Path
from typing import Any

import cv2
import httpx

from app.core.vision.camera import save_calibration
from app.settings import hash_key
from app.simulation.synth import demo_scene, hbvcam_truth, render_stereo

KEY = "bench-ui-writer-key"
BOBBIN_ROI = "760,560,480,480"
HISTORY_H, EVERY_MIN = 24, 20
FLAGS = ["low_match_score", "partial_occlusion", "left_right_disagree"]


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _start(folder: Path) -> tuple[subprocess.Popen[bytes], str]:
    layout = folder / "layout.yaml"
    layout.write_text(resources.files("app").joinpath("examples/layout.yaml").read_text())
    calib = folder / "calib.yaml"
    save_calibration(hbvcam_truth(), calib)
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("YARN_")}
    env.update({"YARN_DATABASE_URL": f"sqlite:///{folder / 'ui.db'}", "YARN_LAYOUT": str(layout),
                "YARN_CALIBRATION": str(calib), "YARN_API_KEYS": f"writer:{hash_key(KEY)}",
                "YARN_AUTO_UPGRADE": "true"})
    proc = subprocess.Popen([sys.executable, "-m", "uvicorn", "app.main:app", "--host", "127.0.0.1", "--port",
                             str(port), "--log-level", "warning", "--no-access-log"], env=env)
    base = f"http://127.0.0.1:{port}"
    for _ in range(240):
        try:
            if httpx.get(base + "/health", timeout=1).status_code == 200:
                return proc, base
        except httpx.HTTPError:
            time.sleep(0.25)
    proc.kill()
    raise SystemExit("the service did not start")


def _populate(base: str, seed: int) -> int:
    """A day of readings every 20 min for every spindle: bobbins at every stage, a few changes, a few flagged
    readings, some spindles not read for hours (stale) and some never; two robots' heartbeats."""
    rng = random.Random(seed)
    spindles = [s["spindle"] for s in httpx.get(base + "/spindles", headers={"X-API-Key": KEY},
                                                params={"limit": 1000}).json()["items"]]
    now = datetime.now(UTC)
    items: list[dict[str, Any]] = []
    for sid in spindles:
        if rng.random() < 0.03:
            continue  # never read
        radius, rate = rng.uniform(25, 110), rng.uniform(1.0, 4.0)  # mm per hour, roughly
        stop_h = HISTORY_H + (rng.uniform(5, 8) if rng.random() < 0.05 else 0)  # stale: last read hours ago
        for k in range(int(HISTORY_H * 60 / EVERY_MIN)):
            at = now - timedelta(hours=stop_h) + timedelta(minutes=EVERY_MIN * k)
            if at > now - timedelta(hours=stop_h - HISTORY_H):
                break
            radius -= rate * EVERY_MIN / 60
            if radius < 20:
                radius = 110.0  # a new bobbin
            items.append({"client_id": f"{sid}-{k}", "spindle_id": sid, "measured_at": at.isoformat(),
                          "radius_mm": round(radius + rng.gauss(0, 0.08), 3), "core_radius_mm": 19.0,
                          "core_source": "measured", "margin_mm": round(radius - 19.0, 3), "uncertainty_mm": 0.08,
                          "flags": [rng.choice(FLAGS)] if rng.random() < 0.02 else [], "method": "geometric",
                          "source": "patrol"})
    items.sort(key=lambda m: m["measured_at"])
    for i in range(0, len(items), 1000):
        r = httpx.post(base + "/measurements", headers={"X-API-Key": KEY}, json={"measurements": items[i:i + 1000]},
                       timeout=120)
        r.raise_for_status()
    for worker, state in (("robot-aisle-1", "running"), ("robot-aisle-2", "stalled")):
        httpx.post(base + f"/workers/{worker}/heartbeat", headers={"X-API-Key": KEY}, timeout=10,
                   json={"camera_state": state, "queue_length": 3, "last_station": "L02-04-A",
                         "last_frame_at": (now - timedelta(seconds=2 if state == "running" else 95)).isoformat(),
                         "started_at": (now - timedelta(hours=3)).isoformat(), "frames": 5400}).raise_for_status()
    return len(items)


def _browser() -> Any:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    from tests.test_ui_browser import CHROMEDRIVER, CHROMIUM, CHROMIUM_FLAGS

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tempfile.mkdtemp(prefix='chromium-')}")
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)


def _wait(driver: Any, script: str, timeout_s: float = 30.0) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = driver.execute_script(script)
        if value:
            return value
        time.sleep(0.02)
    raise SystemExit(f"timed out: {script}")


def _shop_loads(driver: Any, base: str, loads: int) -> dict[str, Any]:
    """Each load in a fresh tab state (cache off): bytes over the wire for the page and everything it
    fetches for its first render, and the time from navigation to the floor drawn."""
    driver.execute_cdp_cmd("Network.enable", {})
    driver.execute_cdp_cmd("Network.setCacheDisabled", {"cacheDisabled": True})
    rendered, sizes = [], []
    for _ in range(loads):
        driver.get(base + "/ui")
        rendered.append(float(_wait(driver, "return document.documentElement.dataset.rendered")))
        sizes.append(driver.execute_script(
            "const n = performance.getEntriesByType('navigation')[0];"
            "const r = performance.getEntriesByType('resource');"
            "return {total: n.transferSize + r.reduce((a, e) => a + e.transferSize, 0), html: n.transferSize,"
            " decoded: n.decodedBodySize + r.reduce((a, e) => a + e.decodedBodySize, 0),"
            " parts: r.map(e => [new URL(e.name).pathname, e.transferSize, e.decodedBodySize])};"))
    cells = driver.execute_script("return document.querySelectorAll('#floor .cell').length")
    return {"cells": cells, "render_ms": {"median": round(statistics.median(rendered), 1),
                                          "max": round(max(rendered), 1), "all": [round(v) for v in rendered]},
            "transfer_bytes": sizes[-1]["total"], "decoded_bytes": sizes[-1]["decoded"],
            "parts": sizes[-1]["parts"] + [["/ui", sizes[-1]["html"]]]}


def _measure_overhead(base: str, frame: bytes, count: int) -> dict[str, Any]:
    """Wall time of POST /measure with and without overlay, less the measurement's own time."""
    out: dict[str, list[float]] = {"plain": [], "overlay": [], "plain_measure": [], "overlay_measure": [],
                                   "picture_kb": []}
    for i in range(2 * count + 1):
        kind = "overlay" if i % 2 else "plain"
        t0 = time.perf_counter()
        r = httpx.post(base + "/measure", headers={"X-API-Key": KEY}, timeout=120,
                       files={"frame": ("f.jpg", frame, "image/jpeg")},
                       data={"roi": BOBBIN_ROI, "overlay": str(kind == "overlay").lower()})
        wall = (time.perf_counter() - t0) * 1000
        r.raise_for_status()
        if i == 0:
            continue  # the measuring process's first call loads its libraries
        body = r.json()
        out[kind].append(wall - body["elapsed_ms"])
        out[f"{kind}_measure"].append(body["elapsed_ms"])
        if kind == "overlay":
            out["picture_kb"].append(len(body["picture"]["data_base64"]) * 3 / 4 / 1000)
    return {k: round(statistics.median(v), 1) for k, v in out.items()}


def _screenshots(driver: Any, base: str, folder: Path, frame: Path) -> list[str]:
    from selenium.webdriver.common.by import By

    driver.execute_cdp_cmd("Network.setCacheDisabled", {"cacheDisabled": False})
    driver.set_window_size(1400, 1000)
    written = []
    driver.get(base + "/ui")
    _wait(driver, "return document.documentElement.dataset.rendered")
    time.sleep(0.5)
    driver.save_screenshot(str(folder / "ui-shop.png"))
    written.append("ui-shop.png")
    target = driver.execute_script(
        "const c = [...document.querySelectorAll('.cell[data-status=\"low\"]')]; return c.length ? c[0].dataset.spindle"
        " : document.querySelector('.cell').dataset.spindle")
    driver.get(base + f"/ui/spindles/{target}")
    _wait(driver, "return document.querySelector('#chart svg')")
    time.sleep(0.5)
    driver.save_screenshot(str(folder / "ui-spindle.png"))
    written.append("ui-spindle.png")
    driver.get(base + "/ui/measure")
    form = driver.find_element(By.ID, "measure-form")
    form.find_element(By.NAME, "frame").send_keys(str(frame))
    form.find_element(By.ID, "measure-submit").click()
    _wait(driver, "const i = document.getElementById('measure-picture'); return i.complete && i.naturalWidth", 120)
    driver.set_window_size(1400, 1500)
    time.sleep(0.5)
    driver.save_screenshot(str(folder / "ui-measure.png"))
    written.append("ui-measure.png")
    return written


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--loads", type=int, default=10)
    ap.add_argument("--measures", type=int, default=8)
    ap.add_argument("--seed", type=int, default=16)
    ap.add_argument("--screenshots", type=Path, default=None, metavar="DIR")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        proc, base = _start(folder)
        driver = None
        try:
            t0 = time.perf_counter()
            readings = _populate(base, args.seed)
            fill_s = time.perf_counter() - t0
            frame_path = folder / "frame.jpg"
            cv2.imwrite(str(frame_path), render_stereo(hbvcam_truth(), demo_scene(1)).side_by_side(),
                        [cv2.IMWRITE_JPEG_QUALITY, 90])
            dashboard = httpx.get(base + "/dashboard", headers={"X-API-Key": KEY})
            driver = _browser()
            driver.get(base + "/ui/static/ui.css")
            driver.execute_script("window.localStorage.setItem('yarn-margin-api-key', arguments[0])", KEY)
            shop = _shop_loads(driver, base, args.loads)
            overhead = _measure_overhead(base, frame_path.read_bytes(), args.measures)
            shots = _screenshots(driver, base, args.screenshots, frame_path) if args.screenshots else []
        finally:
            if driver is not None:
                driver.quit()
            proc.terminate()
            proc.wait(15)
    print(json.dumps({"date": datetime.now(UTC).date().isoformat(), "machine": platform.platform(),
                      "cpus": os.cpu_count(), "readings": readings, "fill_s": round(fill_s, 1),
                      "dashboard_json_bytes": len(dashboard.content), "shop": shop, "measure_ms": overhead,
                      "screenshots": shots}, indent=1))


if __name__ == "__main__":
    main()
