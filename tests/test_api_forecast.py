"""Issue 12 over HTTP: the loom's state from the MES, and the bobbin changes the MES can log. A real uvicorn
process on loopback, against SQLite and PostgreSQL."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import httpx

from tests.conftest import WRITER_KEY, Server

W = {"X-API-Key": WRITER_KEY}


def _at(minutes: float) -> str:
    return (datetime.now(UTC) + timedelta(minutes=minutes)).isoformat()


def _post(server: Server, spindle: str, readings: list[tuple[float, float]], tag: str) -> None:
    batch = [{"client_id": f"{tag}-{i}", "spindle_id": spindle, "measured_at": _at(minutes), "radius_mm": radius,
              "uncertainty_mm": 0.05} for i, (minutes, radius) in enumerate(readings)]
    r = httpx.post(server.url + "/measurements", json={"measurements": batch}, headers=W)
    assert r.status_code == 201, r.text


def test_a_stopped_loom_holds_its_forecast_still(server: Server) -> None:
    # M2-1 draws s = R^2 - 19^2 at 2000 mm^2/h: readings over the last hour.
    readings = [(-60 + 5 * k, (100.0**2 - 2000.0 * k * 5 / 60) ** 0.5) for k in range(13)]
    _post(server, "M2-1", readings, "stop")
    before = httpx.get(server.url + "/spindles/M2-1/prediction", headers=W).json()
    assert before["state"] == "consuming" and before["predicted_empty_at"] is not None
    r = httpx.put(server.url + "/machines/M2/state", json={"state": "stopped"}, headers=W)
    assert r.status_code == 200 and r.json()["state"] == "stopped" and r.json()["machine"] == "M2"
    held = httpx.get(server.url + "/spindles/M2-1/prediction", headers=W).json()
    assert held["state"] == "stopped" and held["predicted_empty_at"] is not None
    margin = httpx.get(server.url + "/spindles/M2-1/margin", headers=W).json()
    assert margin["prediction_state"] == "stopped"
    r = httpx.put(server.url + "/machines/M2/state", json={"state": "running"}, headers=W)
    assert r.status_code == 200
    assert httpx.get(server.url + "/spindles/M2-1/prediction", headers=W).json()["state"] == "consuming"


def test_machine_state_refuses_bad_input(server: Server) -> None:
    r = httpx.put(server.url + "/machines/nope/state", json={"state": "stopped"}, headers=W)
    assert r.status_code == 404 and r.json()["field"] == "machine_id"
    r = httpx.put(server.url + "/machines/M2/state", json={"state": "paused"}, headers=W)
    assert r.status_code == 422 and r.json()["field"] == "state"
    r = httpx.put(server.url + "/machines/M2/state", json={"state": "stopped", "since": _at(60)}, headers=W)
    assert r.status_code == 422 and r.json()["field"] == "since"
    r = httpx.put(server.url + "/machines/M2/state", json={"state": "stopped"})
    assert r.status_code == 401


def test_detected_and_posted_changes_are_listed_with_evidence(server: Server) -> None:
    # M1-2 runs low, then a full bobbin is read: a change detected at once (up to a nearly full package).
    _post(server, "M1-2", [(-50, 40.0), (-45, 39.5), (-40, 39.0), (-35, 108.0), (-30, 107.6)], "swap")
    r = httpx.post(server.url + "/spindles/M1-2/replacements", json={"operator": "ana", "note": "by hand"},
                   headers=W)
    assert r.status_code == 201
    listed = httpx.get(server.url + "/spindles/M1-2/changes", headers=W)
    assert listed.status_code == 200, listed.text
    body = listed.json()
    assert [c["source"] for c in body] == ["operator", "detected"]
    detected = body[1]
    assert detected["evidence"]["before_radius_mm"] < 41 and detected["evidence"]["after_radius_mm"] == 108.0
    assert detected["evidence"]["confirmed_by_next_reading"] is False
    assert body[0]["operator"] == "ana" and body[0]["note"] == "by hand"
    assert httpx.get(server.url + "/spindles/nope/changes", headers=W).status_code == 404


def test_the_service_forecasts_as_the_pure_model_does(server: Server) -> None:
    """A realistic patrol history (issue 12's conditions) replayed through POST /measurements gives the same
    prediction as the pure model fed the same readings: the stored state round-trips exactly."""
    import numpy as np

    from app.core.forecast import Filter, forecast, observe
    from app.core.yarn import BobbinSpec
    from app.simulation import patrol

    spec = BobbinSpec(core_radius_mm=19, full_radius_mm=110, package_height_mm=150, tex=20, density_g_cm3=0.45,
                      low_pct=25, critical_pct=10)
    end = datetime.now(UTC) - timedelta(minutes=1)
    history = patrol.history(np.random.default_rng(3), spec, end - timedelta(hours=8), hours=8.0)
    readings = [r for r in history.readings if r.measured_at <= end]
    batch = [{"client_id": f"replay-{i}", "spindle_id": "M1-4", "measured_at": r.measured_at.isoformat(),
              "radius_mm": r.radius_mm, "uncertainty_mm": r.uncertainty_mm, "flags": list(r.flags),
              **({"core_radius_mm": r.core_radius_mm, "core_source": "measured"} if r.core_radius_mm else {})}
             for i, r in enumerate(readings)]
    assert len(batch) > 40
    r = httpx.post(server.url + "/measurements", json={"measurements": batch}, headers=W)
    assert r.status_code == 201, r.text
    served = httpx.get(server.url + "/spindles/M1-4/prediction", headers=W).json()
    f = Filter()
    for reading in readings:
        f = observe(f, reading, spec).filter
    pure = forecast(f, spec, datetime.now(UTC))
    assert served["state"] == pure.state and served["readings"] == pure.readings
    assert served["bobbin_changes"] == pure.changes and served["outliers"] == pure.outliers
    if pure.empty_at is None:
        assert served["predicted_empty_at"] is None
    else:
        got = datetime.fromisoformat(served["predicted_empty_at"].replace("Z", "+00:00"))
        assert abs((got - pure.empty_at).total_seconds()) < 60, (got, pure.empty_at)  # "now" differs by a moment
