"""Issue 16 in a real browser: headless Chromium (Debian's chromium + chromium-driver, through selenium)
against a real uvicorn process serving the example shop (288 spindles) on SQLite.

Skipped, with the reason, where Chromium is not installed; ``.ci/run`` installs it, so CI runs these.
The API side of the same features, on both databases: tests/test_ui.py."""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable, Iterator
from datetime import UTC, datetime, timedelta
from importlib import resources
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.conftest import READER_KEY, WRITER_KEY, Server, start_server, stop_server

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
try:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By
except ImportError:  # pragma: no cover - the dev extra installs it
    webdriver = None  # type: ignore[assignment]

pytestmark = pytest.mark.skipif(
    webdriver is None or not (Path(CHROMIUM).exists() and Path(CHROMEDRIVER).exists()),
    reason="headless Chromium is not installed: apt-get install chromium chromium-driver (.ci/run does)",
)
W = {"X-API-Key": WRITER_KEY}
# As the machine's probe starts it: without the background-networking flags Chromium keeps trying Google's
# hosts, which this closed network refuses.
CHROMIUM_FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--disable-quic", "--window-size=1400,1000")


def _layout_text() -> str:
    return resources.files("app").joinpath("examples/layout.yaml").read_text()


@pytest.fixture(scope="module")
def shop(tmp_path_factory) -> Iterator[Server]:
    folder = tmp_path_factory.mktemp("ui-browser")
    srv = start_server(f"sqlite:///{folder / 'yarn.db'}", folder, layout_text=_layout_text(), YARN_UI_POLL_S="1")
    try:
        yield srv
    finally:
        stop_server(srv)


@pytest.fixture(scope="module")
def browser(shop: Server, tmp_path_factory) -> Iterator[Any]:
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        driver.set_page_load_timeout(30)
        driver.get(shop.url + "/ui/static/ui.css")  # the origin, to hold the operator's key as the key form does
        driver.execute_script("window.localStorage.setItem('yarn-margin-api-key', arguments[0])", WRITER_KEY)
        yield driver
    finally:
        driver.quit()


def _wait(what: str, check: Callable[[], Any], timeout_s: float = 15.0) -> Any:
    deadline = time.monotonic() + timeout_s
    while True:
        value = check()
        if value:
            return value
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


def _cells(driver: Any) -> dict[str, dict[str, str]]:
    """Every cell's status and text, read in one script: a poll may redraw the floor between two calls."""
    return driver.execute_script(  # type: ignore[no-any-return]
        "const out = {}; for (const c of document.querySelectorAll('#floor .cell')) "
        "out[c.dataset.spindle] = {status: c.dataset.status, text: c.innerText}; return out;")


def _console_errors(driver: Any) -> list[str]:
    return [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def _post(shop: Server, readings: list[dict[str, Any]]) -> None:
    r = httpx.post(shop.url + "/measurements", headers=W, json={"measurements": readings})
    assert r.status_code == 201, r.text


def _reading(client_id: str, spindle: str, at: datetime, radius: float, flags: list[str] | None = None) -> dict:
    return {"client_id": client_id, "spindle_id": spindle, "measured_at": at.isoformat(), "radius_mm": radius,
            "core_radius_mm": 19.0, "core_source": "measured", "margin_mm": radius - 19.0, "uncertainty_mm": 0.3,
            "flags": flags or [], "method": "geometric", "source": "patrol"}


def test_shop_page_shows_every_spindle_and_updates(shop: Server, browser: Any) -> None:
    browser.get(shop.url + "/ui")
    _wait("the first render", lambda: browser.execute_script("return document.documentElement.dataset.rendered"))
    cells = _cells(browser)
    layout = httpx.get(shop.url + "/spindles", headers=W, params={"limit": 1000}).json()
    assert len(cells) == layout["total"] == 288
    assert set(cells) == {s["spindle"] for s in layout["items"]}
    assert len(browser.find_elements(By.CSS_SELECTOR, "#floor .aisle")) == 6, "the layout's six aisle rows"
    assert cells["L01-01-1"]["status"] == "unknown" and "NO DATA" in cells["L01-01-1"]["text"]
    assert _console_errors(browser) == []

    renders = int(browser.execute_script("return document.documentElement.dataset.renders"))
    time.sleep(2.5)  # polls with nothing new are 304s: no re-render
    assert int(browser.execute_script("return document.documentElement.dataset.renders")) == renders

    _post(shop, [_reading("browser-1", "L01-01-1", datetime.now(UTC), 25.0)])  # 6 mm margin: critical
    cell = _wait("the cell to show the new reading", lambda: (c := _cells(browser)["L01-01-1"])["status"] != "unknown"
                 and c)
    assert cell["status"] == "critical" and "CRITICAL" in cell["text"] and "6.0 mm" in cell["text"]
    counts = browser.find_element(By.CSS_SELECTOR, '.count[data-status="critical"]').text
    assert counts == "CRITICAL 1"
    assert _console_errors(browser) == []


def test_spindle_chart_renders(shop: Server, browser: Any) -> None:
    now = datetime.now(UTC)
    history = [_reading(f"chart-{i}", "L02-03-2", now - timedelta(hours=6) + timedelta(minutes=20 * i),
                        80.0 - 1.2 * i, ["low_match_score"] if i == 5 else None) for i in range(16)]
    _post(shop, history)
    browser.get(shop.url + "/ui/spindles/L02-03-2")
    svg = _wait("the chart", lambda: browser.find_elements(By.CSS_SELECTOR, "#chart svg"))[0]
    assert svg.get_attribute("data-readings") == "16"
    assert len(svg.find_elements(By.CSS_SELECTOR, "circle.reading")) == 15
    assert len(svg.find_elements(By.CSS_SELECTOR, "path.flagged")) == 1
    line = svg.find_element(By.CSS_SELECTOR, "polyline.forecast")
    assert line.size["width"] > 100, "the forecast is drawn out to the run-out"
    status = browser.find_element(By.CSS_SELECTOR, "#margin .status")
    assert status.get_attribute("data-status") == "ok"
    assert len(browser.find_elements(By.CSS_SELECTOR, "#readings tbody tr")) == 16
    assert _console_errors(browser) == []


def test_upload_form_returns_the_annotated_picture(shop: Server, browser: Any, frame_jpeg: bytes, tmp_path: Path
                                                   ) -> None:
    frame = tmp_path / "frame.jpg"
    frame.write_bytes(frame_jpeg)
    browser.get(shop.url + "/ui/measure")
    form = _wait("the form", lambda: browser.find_elements(By.ID, "measure-form"))[0]
    form.find_element(By.NAME, "frame").send_keys(str(frame))
    form.find_element(By.NAME, "roi").send_keys("760,560,480,480")
    form.find_element(By.NAME, "spindle_id").send_keys("L03-01-4")
    form.find_element(By.ID, "measure-submit").click()
    box = _wait("the result", lambda: next((b for b in browser.find_elements(By.ID, "measure-result")
                                             if b.get_attribute("data-outcome")), None), timeout_s=60)
    assert box.get_attribute("data-outcome") == "measured", box.text
    assert "Stored as reading" in box.text and "null" not in box.text
    width = _wait("the picture to decode", lambda: browser.execute_script(
        "const i = document.getElementById('measure-picture'); return i.complete && i.naturalWidth"))
    assert width == 1920, "both eyes at half size: the picture of what was measured"
    radius = float(box.find_element(By.CSS_SELECTOR, "table.result tbody td:nth-child(2)").text.split()[0])
    served = httpx.get(shop.url + "/spindles/L03-01-4/margin", headers={"X-API-Key": READER_KEY}).json()
    assert served["radius_mm"] == pytest.approx(radius, abs=0.005) and served["source"] == "adhoc"
    assert _console_errors(browser) == []
