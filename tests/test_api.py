"""The service over HTTP: a real uvicorn process on loopback, against SQLite and PostgreSQL."""

from __future__ import annotations

import concurrent.futures
import struct
import time
import zlib
from datetime import datetime
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest

from tests.conftest import ADMIN_KEY, WRITER_KEY, Server

W = {"X-API-Key": WRITER_KEY}
A = {"Authorization": f"Bearer {ADMIN_KEY}"}


def _m(client_id: str, spindle: str = "M1-1", at: str = "2026-12-13T08:00:00Z", radius: float = 60.0, **kw):
    body = {"client_id": client_id, "spindle_id": spindle, "measured_at": at, "radius_mm": radius,
            "core_radius_mm": 19.0, "core_source": "measured", "margin_mm": radius - 19.0, "uncertainty_mm": 0.05,
            "distance_mm": 600.0, "flags": [], "method": "geometric", "source": "patrol"}
    body.update(kw)
    return body


def _problem(r: httpx.Response, status: int) -> dict:
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    body = r.json()
    assert {"type", "title", "status", "detail"} <= set(body) and body["status"] == status
    return body


def _count(server: Server, spindle: str) -> int:
    return httpx.get(f"{server.url}/spindles/{spindle}/measurements", headers=W).json()["total"]


def test_health_and_ready(server: Server) -> None:
    assert httpx.get(server.url + "/health").json() == {"status": "ok"}
    r = httpx.get(server.url + "/health/ready")
    assert r.status_code == 200 and r.json()["checks"]["database"] == "ok" and r.json()["checks"]["schema"] == "ok"


def test_reads_need_a_key(server: Server) -> None:
    body = _problem(httpx.get(server.url + "/spindles/M1-1/margin"), 401)
    assert "API key is required" in body["detail"]
    _problem(httpx.get(server.url + "/spindles/M1-1/margin", headers={"X-API-Key": "wrong"}), 401)
    assert httpx.get(server.url + "/spindles/M1-1/margin", headers=W).status_code == 200


def test_margin_contract_etag_and_304(server: Server) -> None:
    url = server.url + "/spindles/M1-2/margin"
    first = httpx.get(url, headers=W)
    assert first.status_code == 200 and first.json()["status"] == "unknown"
    assert first.headers["cache-control"] == "no-cache"
    r = httpx.post(server.url + "/measurements", json={"measurements": [
        _m("etag-1", "M1-2", at=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), radius=80.0)]}, headers=W)
    assert r.status_code == 201
    second = httpx.get(url, headers=W)
    body = second.json()
    assert body["status"] == "ok" and body["radius_mm"] == 80.0 and body["margin_mm"] == 61.0
    assert body["machine"] == "M1" and body["position"] == 2 and body["method"] == "geometric"
    expected_mass = 0.45 * np.pi * (80.0**2 - 19.0**2) * 150.0 / 1000.0
    assert body["remaining_mass_g"] == pytest.approx(expected_mass, abs=0.1)
    assert body["remaining_length_m"] == pytest.approx(expected_mass / 20.0 * 1000.0, rel=1e-3)
    assert body["margin_pct"] == pytest.approx(100 * (80.0**2 - 19.0**2) / (110.0**2 - 19.0**2), abs=0.01)
    assert body["measured_at"].endswith("Z") and body["age_s"] >= 0
    assert second.headers["etag"] != first.headers["etag"]
    again = httpx.get(url, headers={**W, "If-None-Match": second.headers["etag"]})
    assert again.status_code == 304 and again.content == b""


def test_status_rules(server: Server) -> None:
    now = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    batch = [_m("st-low", "M1-3", at=now, radius=55.0), _m("st-crit", "M1-4", at=now, radius=35.0),
             _m("st-empty", "M2-1", at=now, radius=19.5), _m("st-stale", "M3-1", at="2020-01-01T00:00:00Z")]
    assert httpx.post(server.url + "/measurements", json={"measurements": batch}, headers=W).status_code == 201
    got = {s: httpx.get(f"{server.url}/spindles/{s}/margin", headers=W).json()["status"]
           for s in ("M1-3", "M1-4", "M2-1", "M3-1")}
    assert got == {"M1-3": "low", "M1-4": "critical", "M2-1": "empty", "M3-1": "stale"}


def test_batch_is_idempotent_and_all_or_nothing(server: Server) -> None:
    batch = {"measurements": [_m("idem-1", "special"), _m("idem-2", "special", at="2026-12-13T08:05:00Z")]}
    first = httpx.post(server.url + "/measurements", json=batch, headers=W)
    assert first.status_code == 201 and first.json()["stored"] == 2
    retry = httpx.post(server.url + "/measurements", json=batch, headers=W)
    assert retry.status_code == 200 and retry.json()["stored"] == 0 and retry.json()["duplicates"] == 2
    assert [i["id"] for i in retry.json()["items"]] == [i["id"] for i in first.json()["items"]]
    assert _count(server, "special") == 2
    bad = {"measurements": [_m("idem-3", "special"), _m("idem-4", "no-such-spindle")]}
    body = _problem(httpx.post(server.url + "/measurements", json=bad, headers=W), 404)
    assert "no-such-spindle" in body["detail"]
    assert _count(server, "special") == 2, "a failed batch stores nothing"


def test_a_reading_from_the_future_is_refused(server: Server) -> None:
    """A robot whose clock runs an hour ahead would otherwise pin the spindle's state for that hour."""
    from datetime import UTC, datetime, timedelta

    before = _count(server, "M1-2")
    ahead = (datetime.now(UTC) + timedelta(hours=1)).isoformat()
    batch = {"measurements": [_m("fut-ok", "M1-2"), _m("fut-bad", "M1-2", at=ahead)]}
    body = _problem(httpx.post(server.url + "/measurements", json=batch, headers=W), 422)
    assert body["field"] == "measurements.1.measured_at" and body["type"].endswith("/clock-ahead")
    assert "ahead of the server clock" in body["detail"] and "YARN_MAX_CLOCK_AHEAD_S" in body["detail"]
    assert _count(server, "M1-2") == before, "the batch stores nothing"
    beat = {"last_frame_at": ahead, "camera_state": "running", "queue_length": 0}
    body = _problem(httpx.post(server.url + "/workers/clock-test/heartbeat", json=beat, headers=W), 422)
    assert body["field"] == "last_frame_at"
    assert "clock-test" not in [w["worker_id"] for w in httpx.get(server.url + "/workers", headers=W).json()]
    body = _problem(httpx.post(server.url + "/spindles/M1-2/replacements", json={"replaced_at": ahead}, headers=W),
                    422)
    assert body["field"] == "replaced_at" and body["type"].endswith("/clock-ahead")


def test_late_measurement_does_not_replace_the_state(server: Server) -> None:
    httpx.post(server.url + "/measurements", json={"measurements": [
        _m("late-new", "M2-1", at="2026-12-13T10:00:00Z", radius=50.0),
        _m("late-old", "M2-1", at="2026-12-13T09:00:00Z", radius=70.0)]}, headers=W)
    hist = httpx.get(server.url + "/spindles/M2-1/measurements", headers=W).json()
    assert hist["items"][0]["client_id"] in ("late-new", "st-empty")


def test_validation_errors_name_the_field(server: Server) -> None:
    r = httpx.post(server.url + "/measurements", content=b"{not json",
                   headers={**W, "content-type": "application/json"})
    body = _problem(r, 422)  # it read "1: JSON decode error", with field "1"
    assert body["field"] == "body" and "not valid JSON" in body["detail"] and "at character 1" in body["detail"]
    body = _problem(httpx.post(server.url + "/measurements", json={"measurements": [
        {**_m("v1"), "radius_mm": -3}]}, headers=W), 422)
    assert body["field"] == "measurements.0.radius_mm"
    body = _problem(httpx.post(server.url + "/measurements", json={"measurements": [
        {**_m("v2"), "measured_at": "2026-12-13T08:00:00"}]}, headers=W), 422)
    assert body["field"] == "measurements.0.measured_at"
    body = _problem(httpx.post(server.url + "/measurements", json={"measurements": [
        {**_m("v3"), "colour": "red"}]}, headers=W), 422)
    assert "colour" in body["field"]
    body = _problem(httpx.get(server.url + "/spindles?limit=0", headers=W), 422)
    assert body["field"] == "limit"
    # The ends of the calendar with an offset have no UTC form (these were 500s from the database layer).
    for edge in ("0001-01-01T00:00:00+14:00", "9999-12-31T23:59:59-14:00"):
        body = _problem(httpx.post(server.url + "/measurements", json={"measurements": [
            {**_m("v4"), "measured_at": edge}]}, headers=W), 422)
        assert body["field"] == "measurements.0.measured_at" and "UTC" in body["detail"]
        body = _problem(httpx.post(server.url + "/spindles/M1-1/replacements", json={"replaced_at": edge},
                                   headers=W), 422)
        assert body["field"] == "replaced_at"
        body = _problem(httpx.post(server.url + "/workers/edge/heartbeat", json={
            "last_frame_at": edge, "camera_state": "running", "queue_length": 0}, headers=W), 422)
        assert body["field"] == "last_frame_at"
        for path, name in (("/spindles/M1-1/measurements", "since"), ("/spindles/M1-1/measurements", "until"),
                           ("/predictions", "before")):
            body = _problem(httpx.get(server.url + path, params={name: edge}, headers=W), 422)
            assert body["field"] == name and "UTC" in body["detail"]
    _problem(httpx.get(server.url + "/spindles/nope/margin", headers=W), 404)
    _problem(httpx.get(server.url + "/machines/nope", headers=W), 404)


def test_listings_and_history(server: Server) -> None:
    page = httpx.get(server.url + "/spindles?machine=M1&limit=2&offset=1", headers=W).json()
    assert page["total"] == 4 and [s["spindle"] for s in page["items"]] == ["M1-2", "M1-3"]
    machines = httpx.get(server.url + "/machines", headers=W).json()
    assert [m["id"] for m in machines] == ["M1", "M2", "M3"] and machines[1]["spindles"] == ["M2-1", "special"]
    detail = httpx.get(server.url + "/machines/M1", headers=W).json()
    assert [s["position"] for s in detail["spindles"]] == [1, 2, 3, 4]
    for i in range(5):
        httpx.post(server.url + "/measurements", json={"measurements": [
            _m(f"h-{i}", "M1-1", at=f"2026-12-12T0{i}:00:00Z", radius=100.0 - i)]}, headers=W)
    hist = httpx.get(server.url + "/spindles/M1-1/measurements",
                     params={"since": "2026-12-12T01:00:00Z", "until": "2026-12-12T04:00:00Z", "limit": 2},
                     headers=W).json()
    assert hist["total"] == 3 and [m["client_id"] for m in hist["items"]] == ["h-3", "h-2"]
    _problem(httpx.get(server.url + "/spindles/M1-1/measurements", params={"since": "2026-12-12T01:00:00"},
                       headers=W), 422)


def test_replacements(server: Server) -> None:
    r = httpx.post(server.url + "/spindles/M1-1/replacements", json={"operator": "anna", "client_id": "rep-1"},
                   headers=W)
    assert r.status_code == 201 and r.json()["created"] is True
    again = httpx.post(server.url + "/spindles/M1-1/replacements", json={"operator": "anna", "client_id": "rep-1"},
                       headers=W)
    assert again.status_code == 200 and again.json()["id"] == r.json()["id"]
    _problem(httpx.post(server.url + "/spindles/nope/replacements", json={}, headers=W), 404)
    _problem(httpx.post(server.url + "/spindles/M1-1/replacements", json={}), 401)


def test_dashboard(server: Server) -> None:
    body = httpx.get(server.url + "/dashboard", headers=W).json()
    assert sum(body["counts"].values()) == 7
    assert [m["id"] for m in body["machines"]] == ["M1", "M2", "M3"]
    order = {"empty": 0, "critical": 1, "low": 2, "stale": 3}
    ranks = [order[s["status"]] for s in body["attention"]]
    assert ranks == sorted(ranks)
    assert body["workers"] == [] and body["generated_at"].endswith("Z")


def test_admin_layout_reload(server: Server) -> None:
    _problem(httpx.post(server.url + "/admin/layout/reload", headers=W), 403)
    r = httpx.post(server.url + "/admin/layout/reload", headers=A)
    assert r.status_code == 200 and r.json() == {"machines": 3, "spindles": 7}


def test_metrics(server: Server) -> None:
    text = httpx.get(server.url + "/metrics").text
    assert "yarn_http_requests_total" in text and "yarn_measurements_stored_total" in text


# --------------------------------------------------------------------------------------------------
# POST /measure
# --------------------------------------------------------------------------------------------------

def test_measure_upload_and_store(server: Server, frame_jpeg: bytes) -> None:
    before = _count(server, "M1-4")
    r = httpx.post(server.url + "/measure", headers=W, timeout=60,
                   files={"frame": ("f.jpg", frame_jpeg, "image/jpeg")},
                   data={"roi": "760,560,480,480", "spindle_id": "M1-4"})
    assert r.status_code == 200, r.text
    body = r.json()
    assert len(body["bobbins"]) == 1 and body["method"] == "geometric" and len(body["stored_ids"]) == 1
    assert 30 < body["bobbins"][0]["radius_mm"] < 45
    assert _count(server, "M1-4") == before + 1
    hist = httpx.get(server.url + "/spindles/M1-4/measurements", headers=W).json()
    assert hist["items"][0]["source"] == "adhoc"


def _png_bomb() -> bytes:
    ihdr = struct.pack(">IIBBBBB", 100_000, 100_000, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + ihdr
            + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr)))


def test_measure_bad_uploads(server: Server, frame_jpeg: bytes) -> None:
    post = lambda **kw: httpx.post(server.url + "/measure", headers=W, timeout=60, **kw)  # noqa: E731
    _problem(post(files={"frame": ("f.jpg", b"GIF89a not an image", "image/jpeg")}), 415)
    _problem(post(files={"frame": ("f.jpg", b"\xff\xd8\xff" + b"\x00" * 9_000_000, "image/jpeg")}), 413)
    body = _problem(post(files={"frame": ("bomb.png", _png_bomb(), "image/png")}), 413)
    assert "pixels" in body["detail"]
    small = cv2.imencode(".jpg", np.zeros((100, 200, 3), np.uint8))[1].tobytes()
    body = _problem(post(files={"left": ("l.jpg", frame_jpeg, "image/jpeg"), "right": ("r.jpg", small, "image/jpeg")}),
                    422)
    assert body["field"] == "right"
    blank = cv2.imencode(".jpg", np.full((1080, 3840, 3), 110, np.uint8))[1].tobytes()
    body = _problem(post(files={"frame": ("b.jpg", blank, "image/jpeg")}), 422)
    assert "no bobbin" in body["detail"]
    body = _problem(post(files={"frame": ("f.jpg", frame_jpeg, "image/jpeg")}, data={"roi": "1,2,3"}), 422)
    assert body["field"] == "roi"
    _problem(post(files={"frame": ("f.jpg", frame_jpeg, "image/jpeg")}, data={"spindle_id": "nope"}), 404)
    _problem(post(files={"frame": ("f.jpg", frame_jpeg, "image/jpeg")}, data={"method": "magic"}), 422)
    _problem(post(data={"spindle_id": "M1-1"}), 422)
    _problem(httpx.post(server.url + "/measure", files={"frame": ("f.jpg", frame_jpeg, "image/jpeg")}), 401)


def test_measure_is_bounded_and_does_not_stall_reads(tmp_path: Path, frame_jpeg: bytes) -> None:
    from tests.conftest import start_server, stop_server

    srv = start_server(f"sqlite:///{tmp_path / 'busy.db'}", tmp_path, YARN_MEASURE_QUEUE="1")
    try:
        def measure() -> tuple[httpx.Response, float]:
            response = httpx.post(srv.url + "/measure", headers=W, timeout=60,
                                  files={"frame": ("f.jpg", frame_jpeg, "image/jpeg")})
            return response, time.perf_counter()

        measure()  # warm the worker process
        with concurrent.futures.ThreadPoolExecutor(4) as pool:
            futures = [pool.submit(measure) for _ in range(4)]
            time.sleep(0.05)
            poll = httpx.get(srv.url + "/spindles/M1-1/margin", headers=W)
            polled_at = time.perf_counter()
            results = [f.result() for f in futures]
        codes = sorted(r.status_code for r, _ in results)
        assert 200 in codes and 503 in codes
        busy = next(r for r, _ in results if r.status_code == 503)
        assert busy.headers["retry-after"] == "5" and busy.json()["type"].endswith("/busy")
        # Not stalled: the read is answered while the measurement it was sent during is still running. An order,
        # not a time limit, so that a loaded machine (which slows both) cannot fail it.
        measured_at = min(at for r, at in results if r.status_code == 200)
        assert poll.status_code == 200 and polled_at < measured_at, (polled_at, measured_at)
    finally:
        stop_server(srv)


def test_predictions_and_schedule(server: Server) -> None:
    now = time.time()
    # M3-1 empties fast: 5-minute patrol readings over the last hour of a package that lasts 3 hours.
    full = 110.0**2 - 19.0**2
    batch = []
    for k in range(13):
        t = now - 3600 + 300 * k
        s = full - full / 3.0 * (t - (now - 3600)) / 3600.0
        batch.append(_m(f"pred-{k}", "M3-1", at=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t)),
                        radius=float(np.sqrt(s + 19.0**2)), uncertainty_mm=0.05))
    assert httpx.post(server.url + "/measurements", json={"measurements": batch}, headers=W).status_code == 201
    p = httpx.get(server.url + "/spindles/M3-1/prediction", headers=W).json()
    assert p["state"] == "consuming" and p["readings"] == 13
    empty_in_h = (datetime.fromisoformat(p["predicted_empty_at"]).timestamp() - now) / 3600
    assert 1.7 < empty_in_h < 2.3  # two of the three hours are left
    assert p["rate_mm2_per_h"] == pytest.approx(-full / 3, rel=0.05)
    margin = httpx.get(server.url + "/spindles/M3-1/margin", headers=W).json()
    assert margin["prediction_state"] == "consuming" and margin["predicted_empty_at"] == p["predicted_empty_at"]
    soon = httpx.get(server.url + "/predictions", params={"row": 2}, headers=W).json()
    assert [s["spindle"] for s in soon] == ["M3-1"]
    plan = httpx.get(server.url + "/schedule", params={"horizon": "4h"}, headers=W).json()
    assert [v["machine"] for v in plan["visits"]] == ["M3"] and plan["horizon_s"] == 14400
    assert plan["visits"][0]["jobs"][0]["spindle"] == "M3-1"
    nxt = httpx.get(server.url + "/schedule/next", headers=W).json()
    assert nxt["machine"] == "M3"
    assert httpx.get(server.url + "/schedule", params={"horizon": "30m"}, headers=W).json()["visits"] == []
    _problem(httpx.get(server.url + "/schedule", params={"horizon": "soon"}, headers=W), 422)
    _problem(httpx.get(server.url + "/schedule", params={"horizon": "9" * 30}, headers=W), 422)  # found by schemathesis
    _problem(httpx.get(server.url + "/spindles/nope/prediction", headers=W), 404)
    dash = httpx.get(server.url + "/dashboard", headers=W).json()
    assert [v["machine"] for v in dash["plan"]] == ["M3"] and dash["at_risk"][0]["spindle"] == "M3-1"
    # An operator's replacement restarts the model: the next reading begins a new series.
    assert httpx.post(server.url + "/spindles/M3-1/replacements", json={}, headers=W).status_code == 201
    after = httpx.get(server.url + "/spindles/M3-1/prediction", headers=W).json()
    assert after["bobbin_changes"] == p["bobbin_changes"] + 1 and after["predicted_empty_at"] is None


def test_worker_heartbeat(server: Server) -> None:
    """The worker's report: writers post it, readers and the dashboard see it, /health/ready judges its
    frame age; a bad report is a 422 naming the field and stores nothing."""
    from datetime import UTC, datetime, timedelta

    url = f"{server.url}/workers/robot-7/heartbeat"
    now = datetime.now(UTC)
    beat = {"last_frame_at": now.isoformat(), "camera_state": "running", "queue_length": 3,
            "last_station": "M1-A", "errors": ["skipped a frame: frozen"]}
    assert httpx.post(url, json=beat).status_code == 401
    r = httpx.post(url, json=beat, headers=W)
    assert r.status_code == 200, r.text
    assert r.json()["queue_length"] == 3 and r.json()["reported_at"].endswith("Z")
    bad = _problem(httpx.post(url, json={**beat, "camera_state": "dancing"}, headers=W), 422)
    assert "camera_state" in str(bad)
    _problem(httpx.post(f"{server.url}/workers/bad%20id/heartbeat", json=beat, headers=W), 422)
    listed = httpx.get(f"{server.url}/workers", headers=W).json()
    assert [(w["worker_id"], w["camera_state"], w["queue_length"]) for w in listed] == [("robot-7", "running", 3)]
    dash = httpx.get(server.url + "/dashboard", headers=W).json()
    assert dash["workers"][0]["errors"] == ["skipped a frame: frozen"]
    assert httpx.get(server.url + "/health/ready").status_code == 200
    old = (now - timedelta(hours=1)).isoformat()
    assert httpx.post(url, json={**beat, "last_frame_at": old, "camera_state": "running"}, headers=W).status_code == 200
    ready = _problem(httpx.get(server.url + "/health/ready"), 503)
    assert "robot-7" in ready["detail"] and "old" in ready["detail"] and ready["worker"] == "robot-7"
    httpx.post(url, json=beat, headers=W)  # leave the shared server ready


def test_a_failing_or_frameless_camera_shows_at_once(server: Server) -> None:
    """Issue 13: the heartbeat's counters are stored and listed; a camera the capture reports failed or
    stalled fails /health/ready with its first report (not once a frame has aged), as does a worker that
    has had no frame since it started; /metrics says the same per worker; an admin retires a worker."""
    from datetime import UTC, datetime, timedelta

    now = datetime.now(UTC)
    url = f"{server.url}/workers/robot-9/heartbeat"
    beat = {"last_frame_at": now.isoformat(), "camera_state": "running", "queue_length": 0, "errors": [],
            "started_at": (now - timedelta(minutes=5)).isoformat(), "frames": 40,
            "skipped": {"frozen": 2, "truncated": 1}, "restarts": 1}
    r = httpx.post(url, json=beat, headers=W)
    assert r.status_code == 200, r.text
    assert r.json()["skipped"] == {"frozen": 2, "truncated": 1} and r.json()["camera_problem"] is None
    ready = httpx.get(server.url + "/health/ready")
    assert ready.status_code == 200
    mine = next(w for w in ready.json()["workers"] if w["worker_id"] == "robot-9")
    assert mine["skipped"] == {"frozen": 2, "truncated": 1} and mine["restarts"] == 1 and mine["problem"] is None
    assert mine["frames"] == 40 and mine["last_frame_age_s"] < 60
    text = httpx.get(server.url + "/metrics").text
    assert 'yarn_worker_camera_ok{worker="robot-9"} 1.0' in text
    assert 'yarn_worker_frames_skipped{reason="frozen",worker="robot-9"} 2.0' in text
    assert 'yarn_worker_capture_restarts{worker="robot-9"} 1.0' in text
    # Stalled (frames skipped as frozen): not ready at once, although the last frame is fresh.
    httpx.post(url, json={**beat, "camera_state": "stalled", "errors": ["no frame for 10 s, restarting"]}, headers=W)
    ready = _problem(httpx.get(server.url + "/health/ready"), 503)
    assert "robot-9" in ready["detail"] and "stalled" in ready["detail"] and "no frame for 10 s" in ready["detail"]
    assert 'yarn_worker_camera_ok{worker="robot-9"} 0.0' in httpx.get(server.url + "/metrics").text
    # A worker that never had a frame, started long enough ago: not ready.
    httpx.post(url, json={**beat, "last_frame_at": None, "camera_state": "starting", "frames": 0}, headers=W)
    ready = _problem(httpx.get(server.url + "/health/ready"), 503)
    assert "no good frame" in ready["detail"]
    mine = next(w for w in ready["workers"] if w["worker_id"] == "robot-9")
    assert mine["last_frame_age_s"] is None and "no good frame" in mine["problem"]
    listed = {w["worker_id"]: w for w in httpx.get(server.url + "/workers", headers=W).json()}
    assert "no good frame" in listed["robot-9"]["camera_problem"]
    # A bad counter is a 422 naming it: negative, beyond the database's integer, a reason that is no word.
    assert "skipped" in str(_problem(httpx.post(url, json={**beat, "skipped": {"frozen": -1}}, headers=W), 422))
    assert "frames" in str(_problem(httpx.post(url, json={**beat, "frames": 2**70}, headers=W), 422))
    assert "skipped" in str(_problem(httpx.post(url, json={**beat, "skipped": {"\u00b0Y:J": 1}}, headers=W), 422))
    # Retired: writers may not, admins may; then it is gone from health and metrics; unknown: 404.
    assert httpx.delete(f"{server.url}/workers/robot-9", headers=W).status_code == 403
    assert httpx.delete(f"{server.url}/workers/robot-9", headers=A).status_code == 204
    assert httpx.get(server.url + "/health/ready").status_code == 200
    assert "robot-9" not in httpx.get(server.url + "/metrics").text
    missing = _problem(httpx.delete(f"{server.url}/workers/robot-9", headers=A), 404)
    assert "robot-9" in missing["detail"]


def test_shape_is_stored_and_a_mismatch_flagged(server: Server) -> None:
    """A cone measured on a spindle whose bobbin type is a cylinder: stored with its shape, half-angle,
    profile and volume, flagged shape_mismatch; the margin shows the shape. A bad profile is a 422."""
    from datetime import UTC, datetime, timedelta

    # Later than anything the other tests stored on M3-1 (the forecast test's last reading is stamped with its
    # own "now", which on a fast machine is under 2 s ago), so these readings become the spindle's state.
    # The readings are stamped a few seconds ahead (within YARN_MAX_CLOCK_AHEAD_S): the predictions test
    # records a bobbin change on M3-1 at its "now", and a reading stamped before a change is history only.
    current = httpx.get(server.url + "/spindles/M3-1/margin", headers=W).json()["measured_at"]
    now = datetime.now(UTC) + timedelta(seconds=3)
    if current is not None:
        now = max(now, datetime.fromisoformat(current.replace("Z", "+00:00")) + timedelta(seconds=3))
    profile = {"top": 60.1, "middle": 64.0, "bottom": 67.9, "large_end": 67.9}
    before = _count(server, "M3-1")
    cone = _m("shape-1", spindle="M3-1", at=(now - timedelta(seconds=2)).isoformat(), radius=64.0, shape="cone",
              half_angle_deg=3.0, radius_profile_mm=profile, yarn_volume_cm3=1790.5)
    r = httpx.post(server.url + "/measurements", json={"measurements": [cone]}, headers=W)
    assert r.status_code == 201, r.text
    items = httpx.get(server.url + "/spindles/M3-1/measurements", headers=W).json()["items"]
    stored = next(i for i in items if i["client_id"] == "shape-1")
    assert stored["shape"] == "cone" and stored["half_angle_deg"] == 3.0 and stored["yarn_volume_cm3"] == 1790.5
    assert stored["radius_profile_mm"] == profile and "shape_mismatch" in stored["flags"]
    margin = httpx.get(server.url + "/spindles/M3-1/margin", headers=W).json()
    assert margin["shape"] == "cone" and margin["half_angle_deg"] == 3.0 and "shape_mismatch" in margin["flags"]
    cylinder = _m("shape-2", spindle="M3-1", at=(now - timedelta(seconds=1)).isoformat(), radius=63.0,
                  shape="cylinder")
    assert httpx.post(server.url + "/measurements", json={"measurements": [cylinder]}, headers=W).status_code == 201
    margin = httpx.get(server.url + "/spindles/M3-1/margin", headers=W).json()
    assert margin["shape"] == "cylinder" and "shape_mismatch" not in margin["flags"]
    bad = _m("shape-3", spindle="M3-1", shape="cone", radius_profile_mm={"top": 60.0})
    body = _problem(httpx.post(server.url + "/measurements", json={"measurements": [bad]}, headers=W), 422)
    assert "radius_profile_mm" in str(body)
    assert _count(server, "M3-1") == before + 2
