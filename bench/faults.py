"""The worker under camera and process faults, with real processes (issue 13).

    .venv/bin/python -m bench.faults [--scenario NAME ...] [--out bench/out/faults.json]

Every scenario starts a real API (uvicorn on loopback, SQLite file) and a real ``yarn-margin worker``
(capture child, durable queue) on a recorded patrol of the test shop (``tests/worker_scenes.py``: two
stations of two stacked bobbins, 35-100 mm, so a reading under another spindle is off by 15 mm or more),
injects its fault and counts:

- produced: readings the worker queued (its log's station lines);
- stored: readings the API holds; wrong: stored ones more than 1 mm from their own spindle's truth;
- duplicated: stored readings beyond one per ``client_id``;
- left: readings still in the worker's queue when it stopped; lost: produced - stored - left;
- health_s: seconds from the worker's start (or from the fault) until ``/health/ready`` says ``camera``
  (for the faults that must show there; the target is 15 s).

Scenarios: baseline, corrupt_frames, frozen_camera, wrong_station, missing_device, never_started, hung_read,
camera_lost, kill_worker, kill_api. ``tests/test_worker.py`` runs them as tests (kill -9 of the API and of
the worker as tests of their own there).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import httpx
import numpy as np

from tests.conftest import ROOT, WRITER_KEY, Server, free_port, start_server, stop_server
from tests.worker_scenes import STATIONS, TRUTH, make_recording, write_manifest, write_plan

WRONG_MM = 1.0  # the test shop's radii differ by 15 mm and more: a reading this far off is another spindle's
HEALTH_TARGET_S = 15.0


@dataclass
class Outcome:
    scenario: str
    produced: int = 0
    stored: int = 0
    wrong: int = 0
    duplicated: int = 0
    left: int = 0
    lost: int = 0
    health_s: float | None = None  # None: health never showed the fault (or none was expected)
    expect_health: bool = False
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Integrity, and the fault shown at all: what the tests hold every run to (tests/test_worker.py)."""
        shown = not self.expect_health or self.health_s is not None
        return self.wrong == 0 and self.lost == 0 and self.duplicated == 0 and shown

    @property
    def in_time(self) -> bool:
        """The fault shown within the target (15 s from the worker's start): a benchmark figure, not a test's,
        because the time holds the worker's start-up, which a loaded machine stretches."""
        return not self.expect_health or (self.health_s is not None and self.health_s <= HEALTH_TARGET_S)


# -- recordings ----------------------------------------------------------------------------------------

def _write_folder(folder: Path, frames: list[np.ndarray], stations: list[str | None]) -> Path:
    """A replay folder of JPEG frames (as a camera writes them) with its station manifest."""
    folder.mkdir(parents=True, exist_ok=True)
    for i, frame in enumerate(frames):
        ok, jpeg = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, 92])
        assert ok
        (folder / f"f{i:03d}.jpg").write_bytes(jpeg.tobytes())
    write_manifest(folder / "stations.json", stations)
    return folder


def _patrol_frames(corrupt: bool = False) -> tuple[list[np.ndarray], list[str | None]]:
    """The recorded patrol, station by station; ``corrupt``: two frames per station with a flat grey tail
    (an incomplete MJPEG frame), which the capture must skip without moving any frame to another station."""
    recording = make_recording()
    frames: list[np.ndarray] = []
    stations: list[str | None] = []
    for station, shots in recording.frames.items():
        for i, shot in enumerate(shots):
            frames.append(shot)
            stations.append(station)
            if corrupt and i in (1, 2):
                bad = shot.copy()
                bad[-200:] = 128
                frames.append(bad)
                stations.append(station)
    return frames, stations


# -- processes -----------------------------------------------------------------------------------------

def _worker(plan: Path, api: str, folder: Path, *extra: str) -> subprocess.Popen[bytes]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("YARN_")}
    env["YARN_WORKER_KEY"] = WRITER_KEY
    log = open(folder / "worker.log", "ab")  # noqa: SIM115 - closed with the process
    return subprocess.Popen([sys.executable, "-m", "app.cli", "worker", "--plan", str(plan), "--api", api,
                             "--queue", str(folder / "queue.db"), "--worker-id", "robot-1", *extra],
                            env=env, cwd=str(ROOT), stdout=log, stderr=subprocess.STDOUT)


def _stored(server: Server) -> list[dict[str, Any]]:
    out = []
    for sid in TRUTH:
        r = httpx.get(f"{server.url}/spindles/{sid}/measurements", params={"limit": 500},
                      headers={"X-API-Key": WRITER_KEY}, timeout=10)
        r.raise_for_status()
        out.extend(r.json()["items"])
    return out


def _queued_in_log(folder: Path) -> int:
    text = (folder / "worker.log").read_text(errors="replace") if (folder / "worker.log").exists() else ""
    return sum(int(m) for m in re.findall(r"frames, (\d+) of \d+ spindles queued", text))


def _left(folder: Path) -> int:
    from worker.queue import DurableQueue

    if not (folder / "queue.db").exists():
        return 0
    q = DurableQueue(folder / "queue.db")
    try:
        return len(q)
    finally:
        q.close()


def _camera_fault_shown(server: Server) -> bool:
    try:
        r = httpx.get(server.url + "/health/ready", timeout=5)
    except httpx.HTTPError:
        return False
    return r.status_code == 503 and r.json().get("failing") == "camera"


def _watch_health(server: Server, proc: subprocess.Popen[bytes], since: float, limit_s: float) -> float | None:
    """Seconds from ``since`` until /health/ready reports the camera, polling every 0.25 s."""
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline and proc.poll() is None:
        if _camera_fault_shown(server):
            return round(time.monotonic() - since, 1)
        time.sleep(0.25)
    return None


def _finish(out: Outcome, server: Server, folder: Path) -> Outcome:
    stored = _stored(server)
    out.stored = len(stored)
    out.wrong = sum(1 for m in stored if abs(m["radius_mm"] - TRUTH[m["spindle_id"]]) > WRONG_MM)
    out.duplicated = len(stored) - len({m["client_id"] for m in stored})
    out.produced = _queued_in_log(folder)
    out.left = _left(folder)
    out.lost = max(out.produced - out.stored - out.left, 0)
    return out


def _run_patrols(name: str, folder: Path, replay: Path, patrols: int | None = 2,
                 camera: dict[str, object] | None = None,
                 expect_health: bool = False, during: Callable[[Server, subprocess.Popen[bytes]], None] | None = None
                 ) -> Outcome:
    """The common frame: API up, worker for ``patrols`` patrols (None: until ``during`` stops it), health
    watched from the worker's start where the fault must show, then ``during``."""
    server = start_server(f"sqlite:///{folder / 'yarn.db'}", folder)
    out = Outcome(name, expect_health=expect_health)
    try:
        plan = write_plan(folder, replay, camera={"settle_frames": 1, **(camera or {})})
        t0 = time.monotonic()
        proc = _worker(plan, server.url, folder, *([] if patrols is None else ["--patrols", str(patrols)]))
        try:
            if expect_health:
                out.health_s = _watch_health(server, proc, t0, 60.0)
            if during is not None:
                during(server, proc)
            proc.wait(timeout=300)
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                proc.wait(timeout=60)
        return _finish(out, server, folder)
    finally:
        stop_server(server)


# -- scenarios ---------------------------------------------------------------------------------------

def baseline(folder: Path) -> Outcome:
    frames, stations = _patrol_frames()
    return _run_patrols("baseline", folder, _write_folder(folder / "rec", frames, stations))


def corrupt_frames(folder: Path) -> Outcome:
    frames, stations = _patrol_frames(corrupt=True)
    return _run_patrols("corrupt_frames", folder, _write_folder(folder / "rec", frames, stations))


def frozen_camera(folder: Path) -> Outcome:
    """The stream sticks on one image while the robot drives on: every frame is the first one."""
    frames, stations = _patrol_frames()
    return _run_patrols("frozen_camera", folder, _write_folder(folder / "rec", [frames[0]] * len(frames), stations),
                        patrols=1, expect_health=True)


def wrong_station(folder: Path) -> Outcome:
    """The robot stood at M1-B all the time the plan had it at M1-A too: M1-A's spindles get nothing."""
    recording = make_recording()
    shots = recording.frames["M1-B"] * 2
    # Each visit to M1-A waits for its frames until the watchdog's limits; shorter than a real camera's 10 + 10 s
    # here, because this scenario is about station identity, not timing (the others keep the real limits).
    out = _run_patrols("wrong_station", folder, _write_folder(folder / "rec", shots, ["M1-B"] * len(shots)),
                       camera={"frame_timeout_s": 5.0, "startup_grace_s": 5.0})
    out.notes.append("the recording holds no frame of M1-A: its spindles must get no reading")
    return out


def missing_device(folder: Path) -> Outcome:
    """A V4L2 device that is not there (unplugged, or the wrong /dev path); stopped once health shows it."""
    return _run_patrols("missing_device", folder, folder, patrols=None, expect_health=True,
                        camera={"source": "v4l2", "device": "/dev/video99", "replay_path": None},
                        during=lambda _server, proc: proc.send_signal(signal.SIGTERM))


def never_started(folder: Path) -> Outcome:
    """A camera whose every frame is broken (an incomplete MJPEG frame with a flat grey tail): it never
    gives a good frame, and is stopped once health shows it."""
    frames, stations = _patrol_frames()
    broken = []
    for frame in frames:
        bad = frame.copy()
        bad[-200:] = 128
        broken.append(bad)
    return _run_patrols("never_started", folder, _write_folder(folder / "rec", broken, stations), patrols=None,
                        expect_health=True, during=lambda _server, proc: proc.send_signal(signal.SIGTERM))


def hung_read(folder: Path) -> Outcome:
    """Opening the camera blocks inside OpenCV, as a driver after an unplug does (a FIFO nobody writes)."""
    fifo = folder / "stuck.avi"
    os.mkfifo(fifo)
    write_manifest(folder / "stuck.avi.stations.json", ["M1-A"])
    return _run_patrols("hung_read", folder, fifo, patrols=None, expect_health=True,
                        during=lambda _server, proc: proc.send_signal(signal.SIGTERM))


def camera_lost(folder: Path) -> Outcome:
    """The camera goes away mid-patrol: after the first readings are stored its frames vanish."""
    frames, stations = _patrol_frames()
    replay = _write_folder(folder / "rec", frames, stations)
    state: dict[str, float] = {}

    def unplug(server: Server, proc: subprocess.Popen[bytes]) -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not _stored(server):
            time.sleep(0.5)
        shutil.rmtree(replay)
        state["t"] = time.monotonic()
        state["health"] = _watch_health(server, proc, state["t"], 60.0) or -1.0
        proc.send_signal(signal.SIGTERM)

    out = _run_patrols("camera_lost", folder, replay, patrols=50, expect_health=False, during=unplug)
    out.expect_health = True
    out.health_s = state.get("health") if state.get("health", -1.0) >= 0 else None
    return out


def kill_worker(folder: Path) -> Outcome:
    """kill -9 of the worker with readings queued and no API; a restarted worker delivers them."""
    frames, stations = _patrol_frames()
    replay = _write_folder(folder / "rec", frames, stations)
    port = free_port()
    plan = write_plan(folder, replay, camera={"settle_frames": 1})
    out = Outcome("kill_worker")
    proc = _worker(plan, f"http://127.0.0.1:{port}", folder)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and _left(folder) < len(TRUTH):
        time.sleep(0.5)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    server = start_server(f"sqlite:///{folder / 'yarn.db'}", folder, port=port)
    try:
        drain = _worker(plan, server.url, folder, "--patrols", "0")
        drain.wait(timeout=120)
        return _finish(out, server, folder)
    finally:
        stop_server(server)


def kill_api(folder: Path) -> Outcome:
    """kill -9 of the API after its first stored reading; restarted on the same port and database."""
    frames, stations = _patrol_frames()
    replay = _write_folder(folder / "rec", frames, stations)
    port, db = free_port(), f"sqlite:///{folder / 'yarn.db'}"
    server = start_server(db, folder, port=port)
    plan = write_plan(folder, replay, camera={"settle_frames": 1})
    out = Outcome("kill_api")
    proc = _worker(plan, server.url, folder, "--patrols", "3")
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and not _stored(server):
            time.sleep(0.3)
        server.process.send_signal(signal.SIGKILL)
        server.process.wait()
        time.sleep(3)
        server = start_server(db, folder, port=port)
        proc.wait(timeout=300)
        return _finish(out, server, folder)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        stop_server(server)


SCENARIOS: dict[str, Callable[[Path], Outcome]] = {
    f.__name__: f for f in (baseline, corrupt_frames, frozen_camera, wrong_station, missing_device, never_started,
                            hung_read, camera_lost, kill_worker, kill_api)
}


def run(name: str) -> Outcome:
    with tempfile.TemporaryDirectory(prefix=f"faults-{name}-") as tmp:
        return SCENARIOS[name](Path(tmp))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", nargs="*", choices=sorted(SCENARIOS), default=list(SCENARIOS))
    parser.add_argument("--out", type=Path, default=Path("bench/out/faults.json"))
    args = parser.parse_args()
    rows = []
    print("| scenario | produced | stored | wrong spindle | lost | duplicated | left queued | health s | ok "
          "| in 15 s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in args.scenario:
        t0 = time.monotonic()
        out = run(name)
        health = "-" if not out.expect_health else (f"{out.health_s:.1f}" if out.health_s is not None else "never")
        print(f"| {name} | {out.produced} | {out.stored} | {out.wrong} | {out.lost} | {out.duplicated} | {out.left} "
              f"| {health} | {'yes' if out.ok else 'NO'} | {'yes' if out.in_time else 'NO'} |", flush=True)
        rows.append({**asdict(out), "ok": out.ok, "in_time": out.in_time, "seconds": round(time.monotonic() - t0, 1)})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"machine": platform.platform(), "python": platform.python_version(),
                                    "date": time.strftime("%Y-%m-%d"), "stations": list(STATIONS),
                                    "scenarios": rows}, indent=1))


if __name__ == "__main__":
    main()
