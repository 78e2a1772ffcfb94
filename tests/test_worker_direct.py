"""The worker assembled in-process (issue 15, item 5): ``Worker(plan, queue, capture, sender)`` with an
in-process frame source, so stations, fusion, the contract and delivery are tested directly; the
sender delivers over HTTP to a real uvicorn process (SQLite and PostgreSQL). What is about processes
(kill -9, signals, the supervised capture) stays in tests/test_worker.py."""

from __future__ import annotations

from pathlib import Path

import httpx
import pytest

from tests.conftest import WRITER_KEY, Server
from tests.worker_scenes import (
    STATIONS,
    TRUTH,
    InProcessFrames,
    Recording,
    make_recording,
    write_manifest,
    write_plan,
)
from worker.plan import load_plan
from worker.queue import DurableQueue
from worker.runner import Worker
from worker.sender import Sender

W = {"X-API-Key": WRITER_KEY}


@pytest.fixture(scope="module")
def recording() -> Recording:
    return make_recording()


def _worker(tmp_path: Path, server: Server, recording: Recording, worker_id: str,
            extra_views: list[dict[str, object]] | None = None) -> Worker:
    """``extra_views``: more spindle regions at the first station than the recording's bobbins."""
    import yaml

    replay = tmp_path / "unused.avi"
    replay.write_bytes(b"")  # the plan names a replay; the frames come from the in-process source
    write_manifest(tmp_path / "unused.avi.stations.json", [])
    path = write_plan(tmp_path, replay)
    if extra_views:
        doc = yaml.safe_load(path.read_text())
        doc["stations"][0]["spindles"].extend(extra_views)
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
    plan = load_plan(path)
    queue_path = tmp_path / "queue.db"
    return Worker(plan, DurableQueue(queue_path), InProcessFrames(recording),
                  Sender(server.url, WRITER_KEY, worker_id, queue_path), worker_id)


def test_a_patrol_stores_every_spindle_under_its_own_id(server: Server, recording: Recording, tmp_path: Path
                                                        ) -> None:
    worker = _worker(tmp_path, server, recording, "direct-1")
    worker.capture.start()
    queued = sum(worker.run_station(station) for station in worker.plan.stations)
    assert queued == len(TRUTH) and len(worker.queue) == len(TRUTH)
    worker.sender.start()
    assert worker.sender.stop(flush_s=20) == 0 and worker.sender.delivered == len(TRUTH)
    worker.queue.close()
    for spindle, radius in TRUTH.items():
        margin = httpx.get(f"{server.url}/spindles/{spindle}/margin", headers=W).json()
        assert margin["radius_mm"] == pytest.approx(radius, abs=0.5), spindle  # another spindle is 15 mm off
        assert margin["source"] == "patrol"
    history = httpx.get(f"{server.url}/spindles/M1-3/measurements", headers=W).json()["items"][0]
    assert history["station"] == "M1-B" and history["camera_id"] == "test-cam"
    beat = next(w for w in httpx.get(f"{server.url}/workers", headers=W).json() if w["worker_id"] == "direct-1")
    assert beat["camera_state"] == "running" and beat["last_station"] == "M1-B" and beat["frames"] == 6


def test_a_station_without_frames_queues_nothing_and_says_why(server: Server, recording: Recording,
                                                             tmp_path: Path) -> None:
    only_b = Recording({"M1-B": recording.frames["M1-B"]})
    worker = _worker(tmp_path, server, only_b, "direct-2")
    station_a, station_b = worker.plan.stations
    assert worker.run_station(station_a) == 0
    assert any("M1-A" in e and "no frame" in e for e in worker.errors), list(worker.errors)
    assert worker.run_station(station_b) == len(STATIONS["M1-B"])
    assert {p["spindle_id"] for _, _, p in worker.queue.peek()} == set(STATIONS["M1-B"])
    worker.queue.close()


def test_the_sender_sets_aside_only_what_the_api_refuses_for_good(server: Server, tmp_path: Path) -> None:
    queue = DurableQueue(tmp_path / "q.db")
    good = {"spindle_id": "M2-1", "measured_at": "2026-12-13T08:00:00Z", "radius_mm": 70.0, "uncertainty_mm": 0.05}
    queue.put("set-aside-1", {**good, "client_id": "set-aside-1"})
    queue.put("set-aside-2", {**good, "client_id": "set-aside-2", "spindle_id": "no-such-spindle"})
    queue.put("set-aside-3", {**good, "client_id": "set-aside-3", "measured_at": "2026-12-13T08:10:00Z"})
    sender = Sender(server.url, WRITER_KEY, "direct-3", tmp_path / "q.db", heartbeat=lambda: {
        "camera_state": "running", "queue_length": 0})
    sender.start()
    assert sender.stop(flush_s=20) == 0
    assert (sender.delivered, sender.rejected) == (2, 1)
    [(client_id, reason)] = queue.rejected()
    assert client_id == "set-aside-2" and "404" in reason and "no-such-spindle" in reason
    queue.close()
    stored = httpx.get(f"{server.url}/spindles/M2-1/measurements", headers=W).json()["items"]
    assert {"set-aside-1", "set-aside-3"} <= {m["client_id"] for m in stored}


def test_a_sender_without_a_heartbeat_refuses_to_start(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError, match="heartbeat"):
        Sender("http://127.0.0.1:9", None, "x", tmp_path / "q.db").start()


def test_an_empty_position_is_given_up_once_it_cannot_be_fused(server: Server, recording: Recording,
                                                               tmp_path: Path) -> None:
    """Issue 11: a region where no bobbin stands costs up to ROI_PAIR_TRIES side pairs a frame. Once it has
    failed in more frames than the fusion can spare (frames - min_frames + 1), it is not measured again at
    that station; the spindles beside it are measured in every frame and queued."""
    worker = _worker(tmp_path, server, recording, "direct-3",
                     extra_views=[{"spindle": "M1-9", "roi": [40, 40, 260, 360]}])  # bare wall
    plan = worker.plan
    fusion = plan.file.fusion
    assert fusion.frames - fusion.min_frames + 1 < fusion.frames  # the recording's plan leaves room to give up
    station_a = plan.stations[0]
    assert worker.run_station(station_a) == len(STATIONS["M1-A"])
    assert {p["spindle_id"] for _, _, p in worker.queue.peek()} == set(STATIONS["M1-A"])
    given_up = [e for e in worker.errors if "M1-9" in e]
    tried = fusion.frames - fusion.min_frames + 1
    assert len(given_up) == 1 and f"measured in 0 of {tried} frames tried of {fusion.frames}" in given_up[0], given_up
    assert "no measurable bobbin in ROI 40,40,260,360" in given_up[0]
    worker.queue.close()
