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


def test_flags_are_bounded_words(server: Server) -> None:
    # One 32 MB flag made every margin poll of its spindle 32 MB long.
    r = httpx.post(server.url + "/measurements", json={"measurements": [
        _reading("long-flag", flags=["x" * 10_000])]}, headers=W)
    _refused(r, "measurements.0.flags.0", "at most 48")
    r = httpx.post(server.url + "/measurements", json={"measurements": [
        _reading("odd-flag", flags=["Low Match!"])]}, headers=W)
    _refused(r, "measurements.0.flags.0", "pattern")
    r = httpx.post(server.url + "/measurements", json={"measurements": [
        _reading("word-flag", flags=["low_match_score"])]}, headers=W)
    assert r.status_code == 201, r.text
