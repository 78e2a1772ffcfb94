"""Issue 16 over HTTP (a real uvicorn process, SQLite and PostgreSQL): the pages, the dashboard's conditional
poll, a spindle's chart, and the annotated picture of an ad-hoc measurement, stored and bounded.
The pages in a real browser: tests/test_ui_browser.py."""

from __future__ import annotations

import itertools
import re
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta

import cv2
import httpx
import numpy as np
import pytest

from tests.conftest import READER_KEY, WRITER_KEY, Server, _database, start_server, stop_server

W = {"X-API-Key": WRITER_KEY}
R = {"X-API-Key": READER_KEY}
BOBBIN_ROI = "760,560,480,480"  # the demo scene's lower bobbin (tests/test_api.py measures it too)


@pytest.fixture(scope="module", params=["sqlite", "postgres"])
def server(request, tmp_path_factory) -> Iterator[Server]:
    folder = tmp_path_factory.mktemp(f"ui-{request.param}")
    for url in _database(request.param, folder):
        srv = start_server(url, folder, YARN_PICTURES_KEPT="2")
        try:
            yield srv
        finally:
            stop_server(srv)


def _reading(client_id: str, spindle: str, at: datetime, radius: float, flags: list[str] | None = None) -> dict:
    return {"client_id": client_id, "spindle_id": spindle, "measured_at": at.isoformat(), "radius_mm": radius,
            "core_radius_mm": 19.0, "core_source": "measured", "margin_mm": radius - 19.0, "uncertainty_mm": 0.08,
            "flags": flags or [], "method": "geometric", "source": "patrol"}


def _jpeg(data: bytes) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None, "not a JPEG OpenCV can read"
    return image


def test_pages_are_served_without_data_and_locked_down(server: Server) -> None:
    r = httpx.get(server.url + "/", follow_redirects=False)
    assert r.status_code == 307 and r.headers["location"] == "/ui"
    page = httpx.get(server.url + "/ui")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    csp = page.headers["content-security-policy"]
    assert "default-src 'self'" in csp and "script-src 'self'" in csp
    assert "M1-1" not in page.text, "the shell holds no shop data: the script reads it with the key"
    assert not re.search(r"https?://(?!127\.0\.0\.1)", page.text), "no CDN: the edge box has no internet"
    for asset in re.findall(r'(?:src|href)="(/ui/static/[^"?]+)', page.text):
        got = httpx.get(server.url + asset)
        assert got.status_code == 200 and got.content, asset
    assert httpx.get(server.url + "/ui/spindles/M1-1").status_code == 200
    assert httpx.get(server.url + "/ui/measure").status_code == 200
    missing = httpx.get(server.url + "/ui/spindles/nope")
    assert missing.status_code == 404 and "nope" in missing.json()["detail"]


def test_dashboard_conditional_poll(server: Server) -> None:
    first = httpx.get(server.url + "/dashboard", headers=R)
    assert first.status_code == 200 and first.headers["etag"].startswith('W/"')
    tag = first.headers["etag"]
    again = httpx.get(server.url + "/dashboard", headers={**R, "If-None-Match": tag})
    assert again.status_code == 304 and again.content == b"", "nothing changed but the clock"
    now = datetime.now(UTC)
    stored = httpx.post(server.url + "/measurements", headers=W,
                        json={"measurements": [_reading(f"etag-{now.timestamp()}", "M2-1", now, 70.0)]})
    assert stored.status_code == 201, stored.text
    changed = httpx.get(server.url + "/dashboard", headers={**R, "If-None-Match": tag})
    assert changed.status_code == 200 and changed.headers["etag"] != tag
    cell = next(s for m in changed.json()["machines"] for s in m["spindles"] if s["spindle"] == "M2-1")
    assert cell["radius_mm"] == 70.0
    assert httpx.get(server.url + "/dashboard").status_code == 401, "the same key rules as every read"


def test_spindle_chart(server: Server) -> None:
    """A history with a bobbin change and a flagged reading: every reading is drawn with its bar, the flagged
    one marked, the change a line, and the forecast runs from the latest reading to the core."""
    now = datetime.now(UTC)
    t0 = now - timedelta(hours=10)
    readings = [_reading(f"chart-{i}", "M1-3", t0 + timedelta(minutes=30 * i), 40.0 - 0.8 * i) for i in range(8)]
    readings[3]["flags"] = ["low_match_score"]
    readings += [_reading(f"chart-new-{i}", "M1-3", t0 + timedelta(hours=5 + 0.5 * i), 100.0 - 1.5 * i)
                 for i in range(10)]
    assert httpx.post(server.url + "/measurements", headers=W, json={"measurements": readings}).status_code == 201
    assert httpx.get(server.url + "/spindles/M1-3/chart.svg").status_code == 401
    r = httpx.get(server.url + "/spindles/M1-3/chart.svg", headers=R, params={"hours": 24})
    assert r.status_code == 200 and r.headers["content-type"].startswith("image/svg+xml")
    svg = r.text
    assert 'data-readings="18"' in svg and 'data-flagged="1"' in svg
    assert svg.count('class="reading"') == 17 and svg.count('class="reading flagged"') == 1
    changes = httpx.get(server.url + "/spindles/M1-3/changes", headers=R).json()
    assert [c["source"] for c in changes] == ["detected"]
    assert svg.count('class="change"') == 1
    forecast = re.search(r'class="forecast" points="([^"]+)"', svg)
    assert forecast is not None and 'class="interval"' in svg
    xs_ys = [tuple(map(float, p.split(","))) for p in forecast.group(1).split()]
    core_y = float(re.search(r'class="core"[^>]*y1="([\d.]+)"', svg).group(1))  # type: ignore[union-attr]
    assert xs_ys[-1][1] == pytest.approx(core_y, abs=0.2), "the forecast ends at the core"
    assert all(b[1] >= a[1] for a, b in itertools.pairwise(xs_ys)), "and only falls"
    bad = httpx.get(server.url + "/spindles/M1-3/chart.svg", headers=R, params={"hours": 0})
    assert bad.status_code == 422 and bad.json()["field"] == "hours"
    assert httpx.get(server.url + "/spindles/nope/chart.svg", headers=R).status_code == 404


def test_measure_overlay_stored_and_bounded(server: Server, frame_jpeg: bytes) -> None:
    """overlay=true returns the picture of what was measured; stored under a spindle it is kept with the
    reading; beyond YARN_PICTURES_KEPT (2 here) the oldest pictures go and their readings stay."""
    def measure(**data: str) -> httpx.Response:
        return httpx.post(server.url + "/measure", headers=W, timeout=60,
                          files={"frame": ("f.jpg", frame_jpeg, "image/jpeg")},
                          data={"roi": BOBBIN_ROI, "overlay": "true", **data})

    plain = httpx.post(server.url + "/measure", headers=W, timeout=60,
                       files={"frame": ("f.jpg", frame_jpeg, "image/jpeg")}, data={"roi": BOBBIN_ROI})
    assert plain.status_code == 200 and "picture" not in plain.json()
    r = measure()
    assert r.status_code == 200, r.text
    body = r.json()
    picture = body["picture"]
    assert picture["media_type"] == "image/jpeg" and picture["url"] is None and body["stored_ids"] == []
    import base64

    image = _jpeg(base64.b64decode(picture["data_base64"]))
    assert image.shape[1] == picture["width"] == 1920 and image.shape[0] == picture["height"]
    assert body["bobbins"][0]["radius_mm"] == plain.json()["bobbins"][0]["radius_mm"], "drawing changes nothing"

    ids = []
    for _ in range(3):
        stored = measure(spindle_id="M1-2")
        assert stored.status_code == 200, stored.text
        ids.append(stored.json()["stored_ids"][0])
        assert stored.json()["picture"]["url"] == f"/measurements/{ids[-1]}/picture"
    got = httpx.get(server.url + f"/measurements/{ids[-1]}/picture", headers=R)
    assert got.status_code == 200 and got.headers["content-type"] == "image/jpeg"
    assert _jpeg(got.content).shape[1] == 1920
    assert httpx.get(server.url + f"/measurements/{ids[-1]}/picture").status_code == 401
    gone = httpx.get(server.url + f"/measurements/{ids[0]}/picture", headers=R)
    assert gone.status_code == 404 and gone.json()["type"].endswith("no-picture"), "the oldest beyond 2 went"
    hist = httpx.get(server.url + "/spindles/M1-2/measurements", headers=R, params={"limit": 3}).json()["items"]
    assert [m["id"] for m in hist] == ids[::-1], "every reading stays"
    assert [m["picture_url"] for m in hist] == [f"/measurements/{i}/picture" for i in ids[::-1][:2]] + [None]

    failed = measure(roi="0,0,40,40")
    assert failed.status_code == 422 and failed.json()["type"].endswith("measurement-failed")
    assert _jpeg(base64.b64decode(failed.json()["picture"]["data_base64"])).shape[1] == 1920, \
        "a failure shows what it saw"
    assert httpx.get(server.url + "/measurements/999999/picture", headers=R).status_code == 404
