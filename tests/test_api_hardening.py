"""The service under bad input (issue 14): every one of these was a 500, or accepted what it should refuse.

A real uvicorn process on loopback, against SQLite and PostgreSQL (``server`` in conftest)."""

from __future__ import annotations

import httpx
import pytest

from tests.conftest import WRITER_KEY, Server

W = {"X-API-Key": WRITER_KEY}


def _reading(client_id: str, **kw: object) -> dict[str, object]:
    body: dict[str, object] = {"client_id": client_id, "spindle_id": "M1-3", "measured_at": "2026-12-13T08:00:00Z",
                               "radius_mm": 60.0, "uncertainty_mm": 0.05}
    body.update(kw)
    return body


def _refused(r: httpx.Response, field: str, words: str) -> None:
    assert r.status_code == 422, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    body = r.json()
    assert body["field"] == field and words in body["detail"], body


@pytest.mark.parametrize("field", ["client_id", "camera_id", "station"])
def test_a_nul_in_a_reading_is_refused_by_name(server: Server, field: str) -> None:
    # PostgreSQL cannot store U+0000 in text: each of these was a 500 there (SQLite stored it).
    reading = {**_reading(f"nul-{field}"), field: "a\x00b"}
    r = httpx.post(server.url + "/measurements", json={"measurements": [reading]}, headers=W)
    _refused(r, f"measurements.0.{field}", "NUL")


@pytest.mark.parametrize("field", ["operator", "note", "client_id"])
def test_a_nul_in_a_replacement_is_refused_by_name(server: Server, field: str) -> None:
    r = httpx.post(server.url + "/spindles/M1-3/replacements", json={field: "x\x00y"}, headers=W)
    _refused(r, field, "NUL")
    changes = httpx.get(server.url + "/spindles/M1-3/prediction", headers=W)
    assert changes.status_code == 200 and changes.json()["bobbin_changes"] == 0, "nothing is stored"


def test_a_nul_in_a_heartbeat_is_refused_by_name(server: Server) -> None:
    r = httpx.post(server.url + "/workers/nul/heartbeat", json={
        "camera_state": "running", "queue_length": 0, "last_station": "A\x00"}, headers=W)
    _refused(r, "last_station", "NUL")
    r = httpx.post(server.url + "/workers/nul/heartbeat", json={
        "camera_state": "running", "queue_length": 0, "errors": ["x\x00"]}, headers=W)
    _refused(r, "errors.0", "NUL")


def test_flags_are_words_of_the_vocabulary(server: Server) -> None:
    # One 32 MB flag made every margin poll of its spindle 32 MB long.
    r = httpx.post(server.url + "/measurements", json={"measurements": [
        _reading("long-flag", flags=["x" * 10_000])]}, headers=W)
    _refused(r, "measurements.0.flags.0", "Input should be")
    r = httpx.post(server.url + "/measurements", json={"measurements": [
        _reading("odd-flag", flags=["Low Match!"])]}, headers=W)
    _refused(r, "measurements.0.flags.0", "Input should be")
    r = httpx.post(server.url + "/measurements", json={"measurements": [
        _reading("word-flag", flags=["low_match_score"])]}, headers=W)
    assert r.status_code == 201, r.text


def test_plain_uvicorn_on_a_schema_that_is_behind_says_so(tmp_path) -> None:
    """`uvicorn app.main:app` on an old schema answered every request, /health included, with a plain-text
    500. Now: /health answers, /health/ready and every route are 503 problem+json naming the command, and
    the service serves by itself once the schema is upgraded."""
    import subprocess
    import sys
    import time

    from app.db import migrate
    from tests.conftest import start_server, stop_server

    url = f"sqlite:///{tmp_path / 'behind.db'}"
    migrate.upgrade(url, "0003")
    srv = start_server(url, tmp_path, YARN_AUTO_UPGRADE="false")
    try:
        assert httpx.get(srv.url + "/health").json() == {"status": "ok"}
        ready = httpx.get(srv.url + "/health/ready")
        assert ready.status_code == 503 and "yarn-margin db upgrade" in ready.json()["detail"], ready.text
        r = httpx.get(srv.url + "/spindles/M1-1/margin", headers=W)
        assert r.status_code == 503 and r.headers["content-type"].startswith("application/problem+json")
        assert "yarn-margin db upgrade" in r.json()["detail"] and r.headers["retry-after"]
        up = subprocess.run([sys.executable, "-m", "app.cli", "db", "upgrade"], env={
            "YARN_DATABASE_URL": url, "PATH": "/usr/bin:/bin"}, capture_output=True, text=True, timeout=120)
        assert up.returncode == 0, up.stderr
        deadline = time.monotonic() + 15
        while (r := httpx.get(srv.url + "/spindles/M1-1/margin", headers=W)).status_code == 503:
            assert time.monotonic() < deadline, "the service did not notice the upgrade"
            time.sleep(0.5)
        assert r.status_code == 200 and r.json()["spindle"] == "M1-1"
        assert httpx.get(srv.url + "/health/ready").status_code in (200, 503)
        assert "Traceback" not in (tmp_path / "server.log").read_text()
    finally:
        stop_server(srv)


def test_plain_uvicorn_with_a_bad_setting_exits_with_its_name(tmp_path) -> None:
    import os
    import subprocess
    import sys

    from tests.conftest import ROOT, free_port

    env = {k: v for k, v in os.environ.items() if not k.startswith("YARN_")}
    env.update({"YARN_DATABASE_URL": f"sqlite:///{tmp_path / 'x.db'}", "YARN_STALE_AFTER_S": "-5"})
    proc = subprocess.run([sys.executable, "-m", "uvicorn", "app.main:app", "--port", str(free_port())], env=env,
                          cwd=str(ROOT), capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    assert "YARN_STALE_AFTER_S" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def test_an_unparseable_calibration_upload_is_a_422_naming_it(server: Server) -> None:
    """OpenCV 5 raises SystemError on a file it cannot parse: that was a 500 ("the service failed"), logged
    twice and not counted. Now a 422 naming the upload (not the server's temporary path), and counted."""
    import cv2
    import numpy as np

    ok, jpeg = cv2.imencode(".jpg", np.zeros((1080, 3840, 3), np.uint8))
    assert ok
    for text in (b"hello, world\n", b"%YAML:1.0\nM1: 5\n", b"\x00\xff garbage"):
        r = httpx.post(server.url + "/measure", headers=W, files={
            "frame": ("f.jpg", jpeg.tobytes(), "image/jpeg"), "calibration": ("shop-cam.yaml", text, "text/yaml")})
        assert r.status_code == 422, r.text
        body = r.json()
        assert body["field"] == "calibration" and "shop-cam.yaml" in body["detail"], body
        assert "/tmp" not in body["detail"] and "not OpenCV FileStorage YAML" in body["detail"]
    metrics = httpx.get(server.url + "/metrics").text
    counted = [line for line in metrics.splitlines()
               if line.startswith('yarn_measure_failures_total{reason="CalibrationError"}')]
    assert counted and float(counted[0].split()[-1]) >= 3, metrics
    assert "Traceback" not in (server.folder / "server.log").read_text()


def _raw_request(server: Server, head: str, body_parts: list[bytes], pause_s: float = 0.0) -> tuple[int, bytes]:
    """Send a request by hand on a socket (the head, then each part of the body) and return the status the
    server answers with, reading as soon as it answers: the server must not wait for a body it refuses."""
    import socket
    import time
    from urllib.parse import urlsplit

    host, port = urlsplit(server.url).hostname, urlsplit(server.url).port
    with socket.create_connection((host, port), timeout=10) as sock:
        sock.sendall(head.encode("latin-1"))
        for part in body_parts:
            try:
                sock.sendall(part)
            except OSError:  # the server answered and closed: what we are looking for
                break
            time.sleep(pause_s)
        data = b""
        while b"\r\n\r\n" not in data or len(data.split(b"\r\n\r\n", 1)[1]) < _length(data):
            chunk = sock.recv(65536)
            if not chunk:
                break
            data += chunk
    return int(data.split(b" ", 2)[1]), data


def _length(data: bytes) -> int:
    for line in data.split(b"\r\n\r\n", 1)[0].split(b"\r\n"):
        if line.lower().startswith(b"content-length:"):
            return int(line.split(b":", 1)[1])
    return 0


def test_a_write_without_a_key_is_refused_before_its_body(server: Server) -> None:
    """Three unauthenticated 200 MB uploads were spooled to /tmp in full before their 401."""
    import time

    start = time.monotonic()
    status, data = _raw_request(server, "POST /measure HTTP/1.1\r\nHost: x\r\nContent-Type: multipart/form-data; "
                                "boundary=b\r\nContent-Length: 200000000\r\n\r\n", [b"--b\r\n"])
    assert status == 401 and b"application/problem+json" in data
    assert time.monotonic() - start < 5, "answered without waiting for the 200 MB"
    status, _ = _raw_request(server, "POST /measurements HTTP/1.1\r\nHost: x\r\nX-API-Key: wrong\r\n"
                             "Content-Type: application/json\r\nContent-Length: 200000000\r\n\r\n", [b"{"])
    assert status == 401


def test_a_declared_length_above_the_limit_is_a_413_at_once(server: Server) -> None:
    """A 30 MB upload got its 413 only after the whole body had arrived."""
    status, data = _raw_request(server, f"POST /measure HTTP/1.1\r\nHost: x\r\nX-API-Key: {WRITER_KEY}\r\n"
                                "Content-Type: multipart/form-data; boundary=b\r\nContent-Length: 300000000\r\n\r\n",
                                [b"--b\r\n"])
    assert status == 413 and b"4 x YARN_MAX_UPLOAD_BYTES" in data
    status, data = _raw_request(server, f"POST /measurements HTTP/1.1\r\nHost: x\r\nX-API-Key: {WRITER_KEY}\r\n"
                                "Content-Type: application/json\r\nContent-Length: 50000000\r\n\r\n", [b"{"])
    assert status == 413 and b"YARN_MAX_BODY_BYTES" in data


def test_a_streamed_body_is_cut_off_at_the_limit(server: Server) -> None:
    """A chunked body has no length to check up front: it is counted as it arrives."""
    chunk = b"x" * 65536
    framed = f"{len(chunk):x}\r\n".encode() + chunk + b"\r\n"
    status, data = _raw_request(server, f"POST /measurements HTTP/1.1\r\nHost: x\r\nX-API-Key: {WRITER_KEY}\r\n"
                                "Content-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n",
                                [framed] * 200)  # 13 MB, above the 4 MB default
    assert status == 413 and b"YARN_MAX_BODY_BYTES" in data
    ok = httpx.post(server.url + "/measurements", json={"measurements": [_reading("after-stream")]}, headers=W)
    assert ok.status_code == 201, "the service goes on serving"


def test_if_none_match_compares_weakly_and_star_matches(server: Server) -> None:
    """The same tag without W/, or *, gave 200 where RFC 9110's weak comparison gives 304."""
    url = server.url + "/spindles/M2-1/margin"
    etag = httpx.get(url, headers=W).headers["etag"]
    assert etag.startswith('W/"')
    for given in (etag, etag.removeprefix("W/"), "*", f'"other", {etag.removeprefix("W/")}'):
        r = httpx.get(url, headers={**W, "If-None-Match": given})
        assert r.status_code == 304 and r.headers["etag"] == etag, given
    assert httpx.get(url, headers={**W, "If-None-Match": '"other"'}).status_code == 200


def test_openapi_documents_the_problem_answers(server: Server) -> None:
    spec = httpx.get(server.url + "/openapi.json").json()
    answers = spec["paths"]["/spindles/{spindle_id}/margin"]["get"]["responses"]
    for code in ("401", "404", "422", "503"):
        assert "application/problem+json" in answers[code]["content"], code
        assert "detail" in answers[code]["content"]["application/problem+json"]["schema"]["properties"]
    upload = spec["paths"]["/measure"]["post"]["responses"]
    assert {"401", "403", "413", "415", "422", "503"} <= set(upload)


def test_a_reader_key_reads_and_cannot_write(server: Server) -> None:
    from tests.conftest import READER_KEY

    reader = {"X-API-Key": READER_KEY}
    assert httpx.get(server.url + "/spindles/M1-1/margin", headers=reader).status_code == 200
    r = httpx.post(server.url + "/measurements", json={"measurements": [_reading("by-reader")]}, headers=reader)
    assert r.status_code == 403 and "writer" in r.json()["detail"]
    r = httpx.post(server.url + "/spindles/M1-1/replacements", json={}, headers=reader)
    assert r.status_code == 403


def test_after_a_replacement_the_margin_no_longer_shows_the_old_bobbin(server: Server) -> None:
    """Right after POST /replacements, /margin still showed the old reading (status low) while /prediction
    said 0 readings and 1 bobbin change."""
    from datetime import UTC, datetime, timedelta

    def at(minutes: float) -> str:
        return (datetime.now(UTC) + timedelta(minutes=minutes)).strftime("%Y-%m-%dT%H:%M:%SZ")

    url = server.url + "/spindles/special/margin"
    r = httpx.post(server.url + "/measurements", json={"measurements": [
        _reading("old-bobbin", spindle_id="special", measured_at=at(-10), radius_mm=40.0)]}, headers=W)
    assert r.status_code == 201 and httpx.get(url, headers=W).json()["status"] == "low"
    assert httpx.post(server.url + "/spindles/special/replacements", headers=W).status_code == 201  # no body
    view = httpx.get(url, headers=W).json()
    assert view["status"] == "unknown" and view["radius_mm"] is None, view
    # A reading of the old bobbin that arrives late is history, not the spindle's state.
    r = httpx.post(server.url + "/measurements", json={"measurements": [
        _reading("old-bobbin-late", spindle_id="special", measured_at=at(-5), radius_mm=39.0)]}, headers=W)
    assert r.status_code == 201 and httpx.get(url, headers=W).json()["status"] == "unknown"
    r = httpx.post(server.url + "/measurements", json={"measurements": [
        _reading("new-bobbin", spindle_id="special", measured_at=at(0.1), radius_mm=108.0)]}, headers=W)
    view = httpx.get(url, headers=W).json()
    assert view["status"] == "ok" and view["radius_mm"] == 108.0
    history = httpx.get(server.url + "/spindles/special/measurements", headers=W).json()
    assert history["total"] == 3, "every reading is kept as history"


@pytest.mark.parametrize("servers", [1, 2])
def test_several_robots_writing_to_sqlite_get_no_errors(tmp_path, servers: int) -> None:
    """8 clients posting 100-reading batches at once got 500 "database is locked" (one server process and
    two). Now every batch is acknowledged, and every acknowledged reading is stored. A few seconds here;
    bench/sqlite_writers.py runs the minute of the issue's target."""
    from bench.sqlite_writers import run_writers

    load = run_writers(f"sqlite:///{tmp_path / 'writers.db'}", tmp_path, servers, clients=8, batch=100, seconds=6)
    assert not load.errors, load.summary()
    assert load.acknowledged_batches > 8 and load.stored_readings == load.acknowledged_readings, load.summary()


def test_the_api_docs_work_without_internet(server: Server) -> None:
    """/docs loaded Swagger UI from a CDN, so the page was blank on an edge box with no internet. Every
    script and stylesheet the pages name is served by the service itself."""
    import re

    for page in ("/docs", "/redoc"):
        html = httpx.get(server.url + page).text
        assets = re.findall(r'(?:src|href)=["\']([^"\']+)["\']', html) + re.findall(r"url: '([^']+)'", html)
        scripts = [a for a in assets if a.endswith((".js", ".css"))]
        assert scripts, html
        for asset in scripts:
            assert asset.startswith("/"), f"{page} loads {asset} from outside the service"
            r = httpx.get(server.url + asset)
            assert r.status_code == 200 and len(r.content) > 1000, asset


def test_readiness_of_the_service_alone_ignores_the_cameras(server: Server) -> None:
    """The API container's health check: a stalled camera must not mark the API unhealthy."""
    beat = httpx.post(server.url + "/workers/stalled-cam/heartbeat", json={
        "camera_state": "stalled", "queue_length": 0}, headers=W)
    assert beat.status_code == 200
    try:
        assert httpx.get(server.url + "/health/ready").status_code == 503
        alone = httpx.get(server.url + "/health/ready", params={"cameras": "false"})
        assert alone.status_code == 200 and alone.json()["checks"]["database"] == "ok", alone.text
    finally:
        from tests.conftest import ADMIN_KEY

        httpx.delete(server.url + "/workers/stalled-cam", headers={"X-API-Key": ADMIN_KEY})
