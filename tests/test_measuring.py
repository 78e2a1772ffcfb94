"""Frames measured in processes of their own (``worker.measuring``, issue 11): the same readings as in the
worker's own process, each under its own spindle, and a measuring process that dies loses its frame, never
pairs another frame's outcomes with a box."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from app.core.vision.camera import split_side_by_side
from app.core.vision.measure import BobbinMeasurement, MeasureOptions, measure_rois
from tests.worker_scenes import SETTLE, STATIONS, InProcessFrames, Recording, make_recording, write_manifest, write_plan
from worker.measuring import MeasurePool, MeasurerBroken
from worker.plan import load_plan
from worker.queue import DurableQueue
from worker.runner import Worker
from worker.sender import Sender


@pytest.fixture(scope="module")
def recording() -> Recording:
    return make_recording()


def _queued(tmp_path: Path, recording: Recording, processes: int) -> dict[str, dict[str, object]]:
    """Every station of the recording through a worker measuring in ``processes``: spindle -> queued reading."""
    tmp_path.mkdir()
    replay = tmp_path / "unused.avi"
    replay.write_bytes(b"")
    write_manifest(tmp_path / "unused.avi.stations.json", [])
    plan = load_plan(write_plan(tmp_path, replay))
    queue_path = tmp_path / "queue.db"
    worker = Worker(plan, DurableQueue(queue_path), InProcessFrames(recording),
                    Sender("http://127.0.0.1:9", None, "w", queue_path), "w", measure_processes=processes)
    worker.capture.start()
    worker._start_measuring()
    assert worker.measurer is None or worker.measurer.wait_ready(120)
    try:
        for station in plan.stations:
            worker.run_station(station)
    finally:
        if worker.measurer is not None:
            worker.measurer.stop()
    out = {str(p["spindle_id"]): p for _, _, p in worker.queue.peek()}
    worker.queue.close()
    return out


def test_frames_measured_in_processes_read_as_in_the_worker_s_own(recording: Recording, tmp_path: Path) -> None:
    here = _queued(tmp_path / "one", recording, 1)
    there = _queued(tmp_path / "two", recording, 2)
    assert set(here) == set(there) == {s for st in STATIONS.values() for s in st}
    for spindle, reading in here.items():
        other = there[spindle]
        for key in ("radius_mm", "uncertainty_mm", "core_radius_mm", "distance_mm", "flags", "station", "frames"):
            assert other.get(key) == reading.get(key), (spindle, key)


def test_a_measuring_process_that_dies_loses_its_frame_and_the_next_frame_is_measured(recording: Recording,
                                                                                   tmp_path: Path) -> None:
    from app.simulation.synth import hbvcam_truth

    (tmp_path / "unused.avi").write_bytes(b"")
    write_manifest(tmp_path / "unused.avi.stations.json", [])
    plan = load_plan(write_plan(tmp_path, tmp_path / "unused.avi"))
    rois = plan.rois(plan.stations[0])
    frame = recording.frames["M1-A"][SETTLE]
    calib = hbvcam_truth()
    expected = measure_rois(*split_side_by_side(frame), calib, rois, MeasureOptions())
    assert all(isinstance(o, BobbinMeasurement) for o in expected)
    pool = MeasurePool(2)
    try:
        lost = pool.submit(frame, False, calib, rois, MeasureOptions())
        for pid in list(pool._executor._processes):  # type: ignore[union-attr]  # still starting: well before done
            os.kill(pid, signal.SIGKILL)
        with pytest.raises(MeasurerBroken):
            pool.result(lost)
        first = pool.submit(frame, False, calib, rois, MeasureOptions())  # the pool is built again
        second = pool.submit(frame, False, calib, rois[::-1], MeasureOptions())
        with pytest.raises(RuntimeError, match="in the order"):
            pool.result(second)
        for got, want in ((pool.result(first), expected), (pool.result(second), expected[::-1])):
            assert [o.to_dict() for o in got] == [o.to_dict() for o in want]  # type: ignore[union-attr]
    finally:
        pool.stop()


def test_a_pool_needs_two_processes() -> None:
    with pytest.raises(ValueError, match="at least 2"):
        MeasurePool(1)
