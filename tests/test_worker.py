"""The capture worker as real processes: a real uvicorn API on loopback, the worker replaying a real MJPG
recording through OpenCV, a capture child process, a durable SQLite queue. Each test says what it breaks."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest
import yaml

from tests.conftest import ROOT, WRITER_KEY, Server, free_port, start_server, stop_server
from tests.worker_scenes import STATIONS, TRUTH, Recording, make_recording, write_manifest, write_plan
from worker.capture import Capture
from worker.plan import load_plan
from worker.queue import DurableQueue
from worker.watchdog import Policy, backoff_s

SPINDLES = len(TRUTH)


@pytest.fixture(scope="module")
def recording() -> Recording:
    return make_recording()


@pytest.fixture(scope="module")
def avi(recording: Recording, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("recording") / "patrol.avi"
    recording.write_avi(path)
    return path


def _worker(plan: Path, api: str, folder: Path, *extra: str, name: str = "worker") -> subprocess.Popen[bytes]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("YARN_")}
    env["YARN_WORKER_KEY"] = WRITER_KEY
    log = open(folder / f"{name}.log", "ab")  # noqa: SIM115 - closed with the process
    return subprocess.Popen([sys.executable, "-m", "app.cli", "worker", "--plan", str(plan), "--api", api,
                             "--queue", str(folder / "queue.db"), "--worker-id", "robot-1", *extra],
                            env=env, cwd=str(ROOT), stdout=log, stderr=subprocess.STDOUT)


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead but not reaped by its new parent, counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _history(server: Server, spindle: str) -> list[dict]:
    r = httpx.get(f"{server.url}/spindles/{spindle}/measurements", params={"limit": 100},
                  headers={"X-API-Key": WRITER_KEY}, timeout=10)
    assert r.status_code == 200, r.text
    body = r.json()
    return body["items"] if isinstance(body, dict) else body


def _all_measurements(server: Server) -> list[dict]:
    return [m for sid in TRUTH for m in _history(server, sid)]


def _wait(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.3)
    raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")


@pytest.fixture
def api(tmp_path: Path) -> Iterator[Server]:
    srv = start_server(f"sqlite:///{tmp_path / 'yarn.db'}", tmp_path)
    try:
        yield srv
    finally:
        stop_server(srv)


def test_replayed_patrol_is_measured_fused_and_stored(api: Server, avi: Path, tmp_path: Path) -> None:
    """Two patrols of a recorded MJPG AVI (with one frozen frame) against a real API: every spindle twice,
    each within 0.3 mm of the rendered truth, with its station and camera; the heartbeat reaches the API."""
    plan = write_plan(tmp_path, avi)
    proc = _worker(plan, api.url, tmp_path, "--patrols", "2")
    assert proc.wait(timeout=180) == 0, (tmp_path / "worker.log").read_text()[-3000:]
    log = (tmp_path / "worker.log").read_text()
    assert "skipped a frame: frozen" in log
    found = _all_measurements(api)
    assert len(found) == 2 * SPINDLES
    assert len({m["client_id"] for m in found}) == len(found)
    for m in found:
        assert abs(m["radius_mm"] - TRUTH[m["spindle_id"]]) < 0.3, m
        assert m["station"] in STATIONS and m["camera_id"] == "test-cam" and m["source"] == "patrol"
        assert m["spindle_id"] in STATIONS[m["station"]]
    workers = httpx.get(f"{api.url}/workers", headers={"X-API-Key": WRITER_KEY}).json()
    assert [w["worker_id"] for w in workers] == ["robot-1"]
    assert workers[0]["last_frame_at"] is not None and workers[0]["queue_length"] == 0
    assert workers[0]["camera_state"] == "stopped" and workers[0]["last_station"] == "M1-B"
    assert len(DurableQueue(tmp_path / "queue.db")) == 0


def test_api_killed_mid_patrol_every_measurement_arrives_exactly_once(avi: Path, tmp_path: Path) -> None:
    """The API is killed (SIGKILL) after the first delivery and restarted on the same port and database
    seconds later; the worker keeps measuring into its queue and delivers the rest: exactly 3 patrols'
    worth, no duplicates."""
    port, db = free_port(), f"sqlite:///{tmp_path / 'yarn.db'}"
    server = start_server(db, tmp_path, port=port)
    plan = write_plan(tmp_path, avi, trigger={"mode": "timer", "interval_s": 1.5})
    proc = _worker(plan, server.url, tmp_path, "--patrols", "3", "--flush-s", "30")
    try:
        _wait(lambda: len(_all_measurements(server)) >= 1, 120, "the first delivery")
        server.process.kill()
        server.process.wait()
        time.sleep(4)
        assert proc.poll() is None, "the worker must survive its API going away"
        server = start_server(db, tmp_path, port=port)
        assert proc.wait(timeout=180) == 0, (tmp_path / "worker.log").read_text()[-3000:]
        found = _all_measurements(server)
        assert len(found) == 3 * SPINDLES
        assert len({m["client_id"] for m in found}) == 3 * SPINDLES
        assert "API unreachable" in (tmp_path / "worker.log").read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
        stop_server(server)


def test_worker_killed_mid_queue_loses_nothing(avi: Path, tmp_path: Path) -> None:
    """With no API, readings pile up in the queue; kill -9 the worker; the queue file keeps them, and a
    later `worker --patrols 0` delivers each exactly once."""
    port = free_port()
    plan = write_plan(tmp_path, avi)
    proc = _worker(plan, f"http://127.0.0.1:{port}", tmp_path)  # runs forever; nothing listens on the port
    queue_file = tmp_path / "queue.db"

    def queued() -> int:
        if not queue_file.exists():
            return 0
        q = DurableQueue(queue_file)
        try:
            return len(q)
        finally:
            q.close()

    try:
        _wait(lambda: queued() >= SPINDLES, 120, "a patrol's readings in the queue")
        children = _children(proc.pid)
        assert children, "the worker runs its camera in a child process"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    # Issue 13: the capture child dies with its worker, even by kill -9 (it would keep the camera open).
    _wait(lambda: not any(_alive(pid) for pid in children), 15, f"the worker's children {children} to exit")
    waiting = queued()
    assert waiting >= SPINDLES
    server = start_server(f"sqlite:///{tmp_path / 'yarn.db'}", tmp_path, port=port)
    try:
        drain = _worker(plan, server.url, tmp_path, "--patrols", "0", name="drain")
        assert drain.wait(timeout=60) == 0, (tmp_path / "drain.log").read_text()[-2000:]
        found = _all_measurements(server)
        assert len(found) == waiting and len({m["client_id"] for m in found}) == waiting
        assert queued() == 0
    finally:
        stop_server(server)


def test_sigterm_stops_cleanly_and_flushes(api: Server, avi: Path, tmp_path: Path) -> None:
    plan = write_plan(tmp_path, avi, trigger={"mode": "timer", "interval_s": 0.5})
    proc = _worker(plan, api.url, tmp_path)
    try:
        _wait(lambda: len(_all_measurements(api)) >= SPINDLES, 120, "a patrol delivered")
    finally:
        proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 0
    assert len(DurableQueue(tmp_path / "queue.db")) == 0
    assert "stopped:" in (tmp_path / "worker.log").read_text()


def test_http_arrival_trigger(api: Server, avi: Path, tmp_path: Path) -> None:
    """The robot controller announces arrivals; unknown stations and paths get a JSON 404."""
    port = free_port()
    plan = write_plan(tmp_path, avi, trigger={"mode": "http", "control_port": port})
    proc = _worker(plan, api.url, tmp_path)
    control = f"http://127.0.0.1:{port}"
    try:
        _wait(lambda: _reachable(control + "/status"), 120, "the control port")
        r = httpx.post(f"{control}/stations/M1-A/arrive")
        assert r.status_code == 202 and r.json()["station"] == "M1-A"
        bad = httpx.post(f"{control}/stations/NOPE/arrive")
        assert bad.status_code == 404 and "unknown station 'NOPE'" in bad.json()["detail"]
        assert httpx.post(f"{control}/elsewhere").status_code == 404
        _wait(lambda: len(_all_measurements(api)) == 2, 120, "station M1-A's two spindles")
        assert {m["spindle_id"] for m in _all_measurements(api)} == set(STATIONS["M1-A"])
        status = httpx.get(control + "/status").json()
        assert status["last_station"] == "M1-A" and status["worker_id"] == "robot-1"
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)


def _reachable(url: str) -> bool:
    try:
        return httpx.get(url, timeout=1).status_code == 200
    except httpx.HTTPError:
        return False


# -- the capture process on its own ------------------------------------------------------------------

def _take_all(capture: Capture, station: str, n: int, timeout_s: float) -> list:
    return list(capture.take(station, n, timeout_s, threading.Event()))


def test_source_that_fails_then_recovers_and_bad_frames_are_skipped(recording: Recording, tmp_path: Path) -> None:
    """A replay folder that is empty at start (a camera that is not there): the capture fails and backs
    off, the worker keeps running; once frames appear it opens them. A truncated JPEG, a flat grey frame
    and a repeated frame are skipped, never measured."""
    empty, folder, link = tmp_path / "empty", tmp_path / "frames", tmp_path / "camera"
    empty.mkdir()
    folder.mkdir()
    write_manifest(empty / "stations.json", [])
    link.symlink_to(empty)  # the "device": swapped atomically to the full folder below
    plan_path = write_plan(tmp_path, link, camera={"settle_frames": 0, "replay_loop": False})
    capture = Capture(load_plan(plan_path), Policy(frame_timeout_s=5, startup_grace_s=5, backoff_base_s=0.5,
                                                   backoff_max_s=2))
    capture.start()
    try:
        _wait(lambda: capture.camera_state == "failed", 60, "the capture to report the missing frames")
        assert "holds no JPEG or PNG frames" in (capture.last_problem or "")
        good = recording.frames["M1-A"][1:4]
        _ok, jpeg = cv2.imencode(".jpg", good[0])
        (folder / "f0.jpg").write_bytes(jpeg.tobytes()[: len(jpeg) // 2])  # truncated
        cv2.imwrite(str(folder / "f1.jpg"), np.full_like(good[0], 128))  # flat grey
        cv2.imwrite(str(folder / "f2.png"), good[0])
        shutil.copy(folder / "f2.png", folder / "f3.png")  # frozen: the same frame again
        cv2.imwrite(str(folder / "f4.png"), good[1])
        write_manifest(folder / "stations.json", ["M1-A"] * 5)
        (tmp_path / "camera.new").symlink_to(folder)
        os.replace(tmp_path / "camera.new", link)  # the camera is plugged in
        frames = _take_all(capture, "M1-A", 2, 30)
        assert len(frames) == 2
        assert np.array_equal(frames[0].frame, good[0]) and np.array_equal(frames[1].frame, good[1])
        # The child reports each skip before it sends the next good frame; the supervisor reads reports
        # every 0.25 s, so give it a moment.
        _wait(lambda: set(capture.skipped) == {"truncated", "flat", "frozen"}, 30, f"skips, got {capture.skipped}")
        assert _take_all(capture, "M1-A", 1, 10) == []  # past the end of a recording that does not loop
        assert capture.camera_state == "ended"
    finally:
        capture.stop()


def _folder_replay(tmp_path: Path, frames: list[np.ndarray | bytes], stations: list[str | None],
                   loop: bool = True, shared_memory: bool = True, policy: Policy | None = None) -> Capture:
    """A capture replaying a folder of frames (arrays as PNG, bytes as a JPEG file) with its manifest."""
    folder = tmp_path / "frames"
    folder.mkdir()
    for i, frame in enumerate(frames):
        if isinstance(frame, bytes):
            (folder / f"f{i:02d}.jpg").write_bytes(frame)
        else:
            cv2.imwrite(str(folder / f"f{i:02d}.png"), frame)
    write_manifest(folder / "stations.json", stations)
    plan_path = write_plan(tmp_path, folder, camera={"settle_frames": 0, "replay_loop": loop})
    policy = policy or Policy(frame_timeout_s=5, startup_grace_s=5, backoff_base_s=0.2, backoff_max_s=0.5)
    return Capture(load_plan(plan_path), policy, shared_memory=shared_memory)


def _kill_child(capture: Capture) -> None:
    """kill -9 of the capture process, as a crash of the driver would do it."""
    proc = capture._proc
    assert proc is not None and proc.pid is not None
    os.kill(proc.pid, signal.SIGKILL)


@pytest.mark.parametrize("shared_memory", [True, False], ids=["ring", "queue"])
def test_a_replay_hands_out_frames_by_station_never_by_position(recording: Recording, tmp_path: Path,
                                                                shared_memory: bool) -> None:
    """Corrupt frames inside a station's frames, stations asked out of recorded order, and a capture killed
    and restarted: every frame handed over is one recorded at the station asked for (issue 13: handed out
    by position, two corrupt frames among 18 put 79 of 90 stored readings under another spindle). Frames
    come through the shared-memory ring (issue 11), or through the queue where there is none; a restart
    makes a new ring and the old one is removed."""
    a, b = recording.frames["M1-A"][1:4], recording.frames["M1-B"][1:4]
    _ok, jpeg = cv2.imencode(".jpg", a[0])
    corrupt = jpeg.tobytes()[: len(jpeg) // 3]
    capture = _folder_replay(tmp_path, [a[0], corrupt, a[1], a[2], b[0], corrupt, b[1], b[2]],
                             ["M1-A"] * 4 + ["M1-B"] * 4, shared_memory=shared_memory)
    capture.start()
    rings: list[str] = []
    try:
        got = _take_all(capture, "M1-B", 3, 30)
        assert [f.station for f in got] == ["M1-B"] * 3
        assert all(np.array_equal(f.frame, e) for f, e in zip(got, b, strict=True))
        got = _take_all(capture, "M1-A", 3, 30)
        assert all(np.array_equal(f.frame, e) for f, e in zip(got, a, strict=True)) and len(got) == 3
        assert (capture._ring is not None) == shared_memory
        rings += [capture._ring.name] if capture._ring else []
        generation = capture._generation
        _kill_child(capture)  # the replay resumes after the last frame handed over: M1-B's first
        got = _take_all(capture, "M1-B", 2, 30)
        assert capture._generation > generation, "the capture was not restarted"
        assert all(np.array_equal(f.frame, e) for f, e in zip(got, b[:2], strict=True)) and len(got) == 2
        rings += [capture._ring.name] if capture._ring else []
    finally:
        capture.stop()
    assert len(set(rings)) == (2 if shared_memory else 0)  # a new ring for the restarted child
    assert not [name for name in rings if (Path("/dev/shm") / name.lstrip("/")).exists()], "a ring was left behind"


def test_a_replay_without_frames_of_the_station_gives_none(recording: Recording, tmp_path: Path) -> None:
    """A station the recording never visited: no frame at all, and the reason names it; never another
    station's frame."""
    capture = _folder_replay(tmp_path, recording.frames["M1-A"][1:3], ["M1-A", "M1-A"])
    capture.start()
    try:
        assert _take_all(capture, "M1-B", 1, 6) == []
        _wait(lambda: "no frame of station M1-B" in (capture.last_problem or ""), 30, "the reason")
    finally:
        capture.stop()


def test_the_next_station_does_not_wait_out_the_backoff_of_the_one_before(recording: Recording, tmp_path: Path
                                                                            ) -> None:
    """Three failed attempts at a station the replay never visited back the camera off for 8 s; the next
    station's frames come at once all the same (stop 28's CI: the failures at M1-A delayed the attempt
    past M1-B's visit, and M1-B's spindles got no reading in the second patrol)."""
    policy = Policy(frame_timeout_s=5, startup_grace_s=5, backoff_base_s=2, backoff_max_s=60)
    capture = _folder_replay(tmp_path, recording.frames["M1-B"][1:4], ["M1-B"] * 3, policy=policy)
    capture.start()
    stop = threading.Event()
    try:
        threading.Thread(target=lambda: (_wait(lambda: capture._state.failures >= 3, 60, "three failures"),
                                         stop.set()), daemon=True).start()
        assert list(capture.take("M1-A", 1, 60, stop)) == []
        assert capture.camera_state == "failed" and backoff_s(capture._state.failures, policy) >= 8
        t0 = time.monotonic()
        got = _take_all(capture, "M1-B", 2, 5)
        assert [f.station for f in got] == ["M1-B", "M1-B"], f"after {time.monotonic() - t0:.1f} s"
    finally:
        stop.set()
        capture.stop()


def test_a_frozen_camera_stays_frozen_across_restarts(recording: Recording, tmp_path: Path) -> None:
    """The same image over and over, and the capture process killed: the frame the new process reads first
    is the one handed over last, and it is skipped as frozen (issue 13: each restart let one through, and
    ten identical images gave six stored readings)."""
    frame = recording.frames["M1-A"][1]
    capture = _folder_replay(tmp_path, [frame] * 6, ["M1-A"] * 6)
    capture.start()
    try:
        assert len(_take_all(capture, "M1-A", 1, 30)) == 1
        generation = capture._generation
        _kill_child(capture)
        _wait(lambda: capture._generation > generation, 30, "the capture to be restarted")
        assert _take_all(capture, "M1-A", 2, 8) == []
        _wait(lambda: capture.skipped.get("frozen", 0) >= 1, 30, f"a frozen skip, got {capture.skipped}")
    finally:
        capture.stop()


def test_hung_camera_is_killed_and_restarted(tmp_path: Path) -> None:
    """Opening a FIFO that nobody writes blocks inside OpenCV, like a driver after an unplug: the watchdog
    kills the capture process after the start-up grace and starts another; the parent never blocks."""
    fifo = tmp_path / "stuck.avi"
    os.mkfifo(fifo)
    write_manifest(tmp_path / "stuck.avi.stations.json", ["M1-A"])
    plan_path = write_plan(tmp_path, fifo)
    capture = Capture(load_plan(plan_path), Policy(frame_timeout_s=1.5, startup_grace_s=1.5, backoff_base_s=0.2))
    capture.start()
    try:
        t0 = time.monotonic()
        assert _take_all(capture, "M1-A", 1, 2.0) == []
        assert time.monotonic() - t0 < 10  # returned after its own 2 s timeout, not stuck behind the open
        _wait(lambda: capture.restarts >= 2, 90, "two watchdog restarts")
        assert "no frame for" in (capture.last_problem or "")
    finally:
        capture.stop()


# -- the fault benchmark's scenarios as tests (bench/faults.py; kill -9 of the API and of the worker are the
# tests above) -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("scenario", ["corrupt_frames", "frozen_camera", "wrong_station", "missing_device",
                                      "never_started", "hung_read", "camera_lost"])
def test_fault_scenario(scenario: str) -> None:
    """Real API and worker processes under the fault: no reading under a wrong spindle, none lost, none
    doubled, and where the camera is at fault, /health/ready says so (within 60 s here; the 15 s target,
    which holds the worker's start-up, is measured by bench/faults.py on an unloaded machine)."""
    from bench.faults import run

    out = run(scenario)
    assert out.ok, out
    if scenario == "corrupt_frames":
        assert out.stored == 2 * len(TRUTH), out  # the corrupt frames cost no spindle its reading
    if scenario == "wrong_station":
        assert out.stored == 2 * len(STATIONS["M1-B"]), out  # M1-A's spindles got nothing, M1-B's theirs
    if scenario in ("frozen_camera", "missing_device", "never_started", "hung_read"):
        assert out.stored == 0 and out.health_s is not None, out


# -- plans, commands and packaging ---------------------------------------------------------------------

def test_example_patrol_plan_is_valid_and_current() -> None:
    from app.layout import load_layout
    from app.simulation.shop import example_plan
    from app.simulation.synth import hbvcam_truth

    plan = load_plan(ROOT / "app" / "examples" / "patrol.yaml")
    layout = load_layout(ROOT / "app" / "examples" / "layout.yaml")
    assert set(plan.spindle_ids()) == set(layout.spindles)
    shipped = (ROOT / "app" / "examples" / "patrol.yaml").read_text()
    assert shipped == example_plan(layout, hbvcam_truth(), "layout.yaml")
    # The simulated camera renders a station before its first frame: its watchdog allows for that (on a
    # loaded 2-core machine the 10-15 s of a real camera killed every render, and the demo never measured).
    assert plan.camera.source == "simulated" and plan.camera.watchdog_policy().startup_grace_s >= 120
    real = plan.camera.model_copy(update={"source": "v4l2"})
    # A real camera: 10 s each, so that one that never starts shows on /health/ready within 15 s (issue 13).
    assert (real.watchdog_policy().frame_timeout_s, real.watchdog_policy().startup_grace_s) == (10.0, 10.0)
    tuned = plan.camera.model_copy(update={"frame_timeout_s": 4.0, "startup_grace_s": 6.0})
    assert (tuned.watchdog_policy().frame_timeout_s, tuned.watchdog_policy().startup_grace_s) == (4.0, 6.0)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d["stations"][0].update(speed=3), "Extra inputs are not permitted"),
    (lambda d: d["stations"][1]["spindles"][0].update(roi=[1800, 0, 300, 100]), "lies outside the 1920x1080"),
    (lambda d: d["stations"].append(dict(d["stations"][0])), "appears twice"),
    (lambda d: d.pop("calibration"), "no calibration"),
    (lambda d: d["camera"].update(source="replay", replay_path=None), "needs replay_path"),
    (lambda d: d["trigger"].update(mode="radio"), "trigger.mode"),
])
def test_bad_patrol_plan_names_the_line(tmp_path: Path, edit, message: str) -> None:
    plan = write_plan(tmp_path, tmp_path)
    doc = yaml.safe_load(plan.read_text())
    edit(doc)
    text = yaml.safe_dump(doc, sort_keys=False)
    plan.write_text(text)
    result = subprocess.run([sys.executable, "-m", "app.cli", "worker", "--plan", str(plan)], cwd=str(ROOT),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    assert str(plan) in result.stderr and message in result.stderr, result.stderr
    if "Extra" in message:  # the unknown key's own line, counted in the file as written
        line = next(i for i, t in enumerate(text.splitlines(), start=1) if "speed:" in t)
        assert f"line {line}: stations[0].speed: Extra inputs are not permitted" in result.stderr


@pytest.mark.parametrize(("content", "message"), [
    ("{", "not JSON (line 1"),
    ('{"frames": "M1-A"}', 'expected {"frames": [station id or null, ...]}'),
    ('{"frames": ["M1-A", 3]}', 'expected {"frames": [station id or null, ...]}'),
    ('{"frames": ["M1-A", null]}', "names 2 frames; the recording has 3"),
])
def test_a_bad_replay_manifest_names_the_file_and_the_fault(tmp_path: Path, content: str, message: str) -> None:
    from worker.sources import SourceError, read_manifest

    path = tmp_path / "rec.avi.stations.json"
    path.write_text(content)
    with pytest.raises(SourceError) as err:
        read_manifest(path, 3)
    assert str(path) in str(err.value) and message in str(err.value), str(err.value)


def test_worker_without_plan_and_with_missing_calibration(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("YARN_")}
    r = subprocess.run([sys.executable, "-m", "app.cli", "worker"], cwd=str(ROOT), env=env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 1 and "no patrol plan" in r.stderr
    plan = write_plan(tmp_path, tmp_path)
    # A replay without its station manifest: refused, naming the setting (issue 13).
    r = subprocess.run([sys.executable, "-m", "app.cli", "worker", "--plan", str(plan)], cwd=str(ROOT), env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "camera.replay_manifest: not found" in r.stderr and "Traceback" not in r.stderr
    write_manifest(tmp_path / "stations.json", [])
    (tmp_path / "calib.yaml").unlink()
    r = subprocess.run([sys.executable, "-m", "app.cli", "worker", "--plan", str(plan)], cwd=str(ROOT), env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "station M1-A: calibration" in r.stderr and "Traceback" not in r.stderr


def test_serve_demo_fills_the_dashboard(tmp_path: Path) -> None:
    """The README's first command: API and worker with the simulated camera; the dashboard comes to show
    measured spindles and the worker's heartbeat; SIGTERM stops both."""
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("YARN_")}
    log = open(tmp_path / "demo.log", "wb")  # noqa: SIM115
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--demo", "--port", str(port)], cwd=tmp_path,
                            env=env, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        def filled() -> bool:
            try:
                d = httpx.get(url + "/dashboard", timeout=5).json()
            except (httpx.HTTPError, ValueError):
                return False
            measured = sum(n for k, n in d["counts"].items() if k != "unknown")
            return measured >= 2 and bool(d["workers"]) and d["workers"][0]["camera_state"] == "running"

        # The minute a new user waits is a benchmark figure (bench/demo_start.py, docs/benchmarks.md); here a
        # loaded CI machine gets three.
        try:
            _wait(filled, 180, "measurements and a heartbeat on the dashboard")
        except AssertionError as exc:
            raise AssertionError(f"{exc}; demo log:\n{(tmp_path / 'demo.log').read_text()[-3000:]}") from None
        assert (tmp_path / "data" / "yarn-margin.db").is_file()
        out = (tmp_path / "demo.log").read_text()
        key = out.split("writer key for POST requests (X-API-Key): ", 1)[1].split()[0]
        assert httpx.post(url + "/measurements", json={}, headers={"X-API-Key": key}).status_code == 422
        # The demo's POST /measure measures with the simulated camera's calibration (it answered "no camera
        # calibration"), on a frame that `yarn-margin demo --save` wrote.
        saved = subprocess.run([sys.executable, "-m", "app.cli", "demo", "--save", str(tmp_path / "frame")],
                               cwd=str(ROOT), env=env, capture_output=True, text=True, timeout=120)
        assert saved.returncode == 0, saved.stderr
        assert {p.name for p in (tmp_path / "frame").iterdir()} == {"frame.jpg", "left.png", "right.png",
                                                                   "calibration.yaml"}
        assert "core nan" not in saved.stdout
        r = httpx.post(url + "/measure", headers={"X-API-Key": key}, timeout=120,
                       files={"frame": ("frame.jpg", (tmp_path / "frame" / "frame.jpg").read_bytes(), "image/jpeg")})
        assert r.status_code == 200 and len(r.json()["bobbins"]) >= 2, r.text
        worker_pid = int(out.split("worker started (pid ", 1)[1].split(")")[0])
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
    assert proc.returncode == 0, (tmp_path / "demo.log").read_text()[-3000:]
    # SIGTERM stops the worker too (uvicorn passes the signal on after its shutdown; that once left
    # the worker running on its own).
    _wait(lambda: not _alive(worker_pid), 60, f"worker pid {worker_pid} to exit")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (exited, not yet reaped by its parent's parent) counts as gone
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def test_docker_files_name_real_entry_points() -> None:
    """No Docker engine runs here: parse the files and check what they name exists."""
    from app.cli import build_parser

    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    services = compose["services"]
    assert set(services) == {"api", "worker"}
    commands = build_parser()._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    for name, svc in services.items():
        cmd = svc["command"]
        assert cmd[0] == "yarn-margin" and cmd[1] in commands, (name, cmd)
        commands[cmd[1]].parse_args(cmd[2:])  # the options it passes exist
        assert svc["restart"] == "unless-stopped" and "healthcheck" in svc
        assert any(v.startswith("yarn-data:") for v in svc["volumes"])
    assert "/dev/video0:/dev/video0" in services["worker"]["devices"]
    # Issue 11: the frame ring (4 slots of 3840x1080x3) fits the worker's /dev/shm.
    from worker.capture import RING_SLOTS
    shm_mb = int(str(services["worker"]["shm_size"]).removesuffix("m"))
    assert shm_mb * 2**20 >= RING_SLOTS * 3840 * 1080 * 3
    # Issue 14: the API had no calibration, ./config was missing, reads needed the worker's key, and the API's
    # health check failed with every stalled camera.
    api_env = services["api"]["environment"]
    assert api_env["YARN_CALIBRATION"] == "/config/calibration.yaml"
    assert "YARN_READER_KEY_ENTRY" in api_env["YARN_API_KEYS"]
    assert "/health/ready?cameras=false" in " ".join(services["api"]["healthcheck"]["test"])
    assert "/health/ready'" in " ".join(services["worker"]["healthcheck"]["test"])
    from app.layout import load_layout
    from worker.plan import load_plan

    layout, plan = load_layout(ROOT / "config" / "layout.yaml"), load_plan(ROOT / "config" / "patrol.yaml")
    assert plan.camera.source == "v4l2" and plan.file.calibration == "/config/calibration.yaml"
    assert all(s.spindle in layout.spindles for station in plan.stations for s in station.spindles)
    assert (ROOT / "config" / "README.md").is_file()
    assert "yarn-data" in compose["volumes"]
    docker = [line for line in (ROOT / "Dockerfile").read_text().splitlines() if line and not line.startswith("#")]
    assert docker[0].startswith("FROM python:3.11-slim")
    users = [line.split()[1] for line in docker if line.startswith("USER ")]
    assert users and users[-1] not in ("root", "0")
    assert any("pip install" in line for line in docker)
    assert any("yarn-margin warm-up" in line for line in docker)  # the kernels compiled into the image
    assert (ROOT / ".dockerignore").is_file()


def test_a_failure_at_a_station_the_worker_has_left_is_that_station_s(recording: Recording, tmp_path: Path) -> None:
    """The capture process fails at M1-A (never recorded) just as the worker moves on to M1-B: the failure is
    M1-A's, so M1-B is one more attempt at once, not a 30 s backoff (CI, stop 31: fault scenario wrong_station lost
    a patrol's M1-B readings; the M1-A failure, seen after the worker had asked for M1-B, backed the camera off past
    M1-B's visit). The supervisor is held on its lock while the worker moves on, so that it sees the failure late."""
    from worker.capture_child import Want

    policy = Policy(frame_timeout_s=5, startup_grace_s=5, backoff_base_s=30, backoff_max_s=60)
    capture = _folder_replay(tmp_path, recording.frames["M1-B"][1:4], ["M1-B"] * 3, policy=policy)
    capture.start()
    try:
        _wait(lambda: capture._proc is not None, 30, "the capture process to be started")
        with capture._lock:
            proc, control = capture._proc, capture._control
            assert proc is not None and control is not None
            capture._request += 1
            capture._station = "M1-A"
            control.put(Want(capture._request, "M1-A", 1))
            _wait(lambda: not proc.is_alive(), 30, "the capture process to fail at M1-A")
            capture._station = "M1-B"  # what take("M1-B") sets
        got = _take_all(capture, "M1-B", 2, 10)
        assert [f.station for f in got] == ["M1-B", "M1-B"], (capture.camera_state, capture.last_problem)
    finally:
        capture.stop()


def test_the_capture_process_acts_on_the_newest_request() -> None:
    """Of the requests waiting when the capture process looks, the newest: the worker may have moved on while
    the process was still starting, and the older station's request would fail it (a replay that never visited
    it) and take the newer one with it. A Stop among them ends it."""
    import multiprocessing

    from worker.capture_child import Stop, Want, _newest

    control = multiprocessing.get_context("spawn").Queue()
    try:
        assert _newest(control, 0) is None
        for cmd in (Want(1, "M1-A", 3), Want(2, "M1-B", 3)):
            control.put(cmd)
        _wait(lambda: not control.empty(), 10, "the requests to arrive")
        time.sleep(0.2)  # a multiprocessing queue's feeder thread hands them over in order
        assert _newest(control, 1.0) == Want(2, "M1-B", 3)
        for cmd in (Want(3, "M1-A", 3), Stop(), Want(4, "M1-B", 3)):
            control.put(cmd)
        time.sleep(0.3)
        assert _newest(control, 1.0) == Stop()
    finally:
        control.close()
