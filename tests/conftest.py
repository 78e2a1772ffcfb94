"""Shared fixtures: paths to the shared real data, and rendered scenes cached per session."""

from __future__ import annotations

import fcntl
import os
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
OPENCV_CALIB = SHARED / "data" / "opencv-stereo-calib"


@pytest.fixture(scope="session")
def opencv_calib_dir() -> Path:
    if not OPENCV_CALIB.is_dir():
        pytest.skip(f"shared calibration data not found at {OPENCV_CALIB}")
    return OPENCV_CALIB


def _made_once(tmp_path_factory: pytest.TempPathFactory, name: str, make: Callable[[], Any]) -> Any:
    """``make()``, computed by one test process of the run and read by the others (pytest-xdist workers share
    the parent of their base temporary folder): an estimated calibration costs 13 s a process. Pickled, so the
    others get the same arrays to the bit, and under a file lock, so none reads a half-written file."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return make()
    shared = tmp_path_factory.getbasetemp().parent
    with (shared / f"{name}.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        done = shared / f"{name}.pickle"
        if done.exists():
            return pickle.loads(done.read_bytes())
        value = make()
        done.write_bytes(pickle.dumps(value))
        return value


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist (``--dist loadgroup``), the tests of a module that use one of its module-scoped
    fixtures run on one process, in the module's order: the fixture (a server with the data earlier tests
    stored, a module's measured sample) is then made once and seen as the module's tests expect."""
    for item in items:
        fixtures = getattr(item, "_fixtureinfo", None)
        if fixtures is None or item.get_closest_marker("xdist_group") is not None:
            continue
        for name in fixtures.names_closure:
            defs = fixtures.name2fixturedefs.get(name)
            if defs and defs[-1].scope == "module":
                item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
                break


@pytest.fixture(scope="session")
def true_calibration():
    from app.simulation.synth import hbvcam_truth

    return hbvcam_truth().rectified()


@pytest.fixture(scope="session")
def estimated_calibration(true_calibration, tmp_path_factory):
    """The camera as a user would have it: calibrated from rendered chessboards, not the truth."""
    from app.core.vision.calibrate import calibrate_stereo
    from app.simulation.synth import chessboard_poses, render_chessboard_pair

    def make():
        views = []
        for i, (R, origin) in enumerate(chessboard_poses(10, seed=77)):
            left, right = render_chessboard_pair(true_calibration, R, origin, seed=i)
            views.append((f"b{i}", left, right))
        return calibrate_stereo(views, (9, 6), 25.0).calibration.rectified()

    return _made_once(tmp_path_factory, "estimated_calibration", make)


@pytest.fixture(scope="session")
def demo_render(true_calibration, tmp_path_factory):
    from app.simulation.synth import demo_scene, render_stereo

    scene = demo_scene(1)
    return _made_once(tmp_path_factory, "demo_render", lambda: (scene, render_stereo(true_calibration, scene)))


@pytest.fixture(scope="session")
def frame_jpeg(demo_render) -> bytes:
    """The demo scene as the camera sends it: one side-by-side JPEG (the uploads of POST /measure)."""
    import cv2

    _, render = demo_render
    ok, buf = cv2.imencode(".jpg", render.side_by_side(), [cv2.IMWRITE_JPEG_QUALITY, 90])
    assert ok
    return bytes(buf.tobytes())


# --------------------------------------------------------------------------------------------------
# The service: databases and a real uvicorn process on loopback
# --------------------------------------------------------------------------------------------------

import contextlib  # noqa: E402
import signal  # noqa: E402
import socket  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import uuid  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from dataclasses import dataclass  # noqa: E402

PG_URL = os.environ.get("YARN_TEST_POSTGRES_URL")  # set by .ci/run; the README test command may leave it unset

TEST_LAYOUT = """
defaults: {bobbin_type: cotton, low_pct: 25, critical_pct: 10}
bobbin_types:
  cotton: {core_radius_mm: 19, full_radius_mm: 110, package_height_mm: 150, tex: 20, density_g_cm3: 0.45}
machines:
  - {id: M1, row: 1, column: 1, spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]}
  - {id: M2, row: 1, column: 2, spindles: [{position: 1}, {position: 2, id: special}]}
  - {id: M3, row: 2, column: 1, spindles: [{position: 1}]}
"""
WRITER_KEY, ADMIN_KEY, READER_KEY = "writer-secret-key", "admin-secret-key", "reader-secret-key"


def _pg_database(base_url: str) -> Iterator[str]:
    """A fresh PostgreSQL database for one fixture's life, dropped afterwards."""
    import psycopg

    name = f"yarn_test_{uuid.uuid4().hex[:12]}"
    admin_dsn = base_url.replace("+psycopg", "")
    with psycopg.connect(admin_dsn, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    try:
        yield base_url.rsplit("/", 1)[0] + "/" + name
    finally:
        with psycopg.connect(admin_dsn, autocommit=True) as conn:
            conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


def _database(kind: str, folder: Path) -> Iterator[str]:
    if kind == "sqlite":
        yield f"sqlite:///{folder / 'yarn.db'}"
        return
    if not PG_URL:
        pytest.skip("YARN_TEST_POSTGRES_URL is not set (.ci/run sets it; the README command skips PostgreSQL)")
    yield from _pg_database(PG_URL)


@pytest.fixture(params=["sqlite", "postgres"])
def database_url(request, tmp_path: Path) -> Iterator[str]:
    yield from _database(request.param, tmp_path)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Server:
    url: str
    database_url: str
    process: subprocess.Popen[bytes]
    folder: Path


def start_server(database_url: str, folder: Path, port: int | None = None, layout_text: str = TEST_LAYOUT,
                 **env: str) -> Server:
    from app.core.vision.camera import save_calibration
    from app.settings import hash_key
    from app.simulation.synth import hbvcam_truth

    layout = folder / "layout.yaml"
    layout.write_text(layout_text)
    calib = folder / "calib.yaml"
    save_calibration(hbvcam_truth(), calib)
    port = port or free_port()
    environ = {k: v for k, v in os.environ.items() if not k.startswith("YARN_")}
    environ.update({
        "YARN_DATABASE_URL": database_url, "YARN_LAYOUT": str(layout), "YARN_CALIBRATION": str(calib),
        "YARN_API_KEYS": f"writer:{hash_key(WRITER_KEY)},admin:{hash_key(ADMIN_KEY)},reader:{hash_key(READER_KEY)}",
        "YARN_AUTO_UPGRADE": "true", "YARN_MAX_UPLOAD_BYTES": "8000000", **env,
    })
    log = open(folder / "server.log", "ab")  # noqa: SIM115 - closed with the process
    proc = subprocess.Popen([sys.executable, "-m", "uvicorn", "app.main:app", "--host", "127.0.0.1",
                             "--port", str(port)], env=environ, stdout=log, stderr=subprocess.STDOUT,
                            cwd=str(ROOT))
    import httpx

    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"server exited: {(folder / 'server.log').read_text()[-2000:]}")
        try:
            if httpx.get(url + "/health", timeout=1.0).status_code == 200:
                return Server(url, database_url, proc, folder)
        except httpx.HTTPError:
            time.sleep(0.2)
    proc.kill()
    raise RuntimeError("server did not start in 60 s")


def stop_server(server: Server) -> None:
    server.process.terminate()
    try:
        server.process.wait(timeout=15)
    except subprocess.TimeoutExpired:
        server.process.kill()


@pytest.fixture(scope="module", params=["sqlite", "postgres"])
def server(request, tmp_path_factory) -> Iterator[Server]:
    folder = tmp_path_factory.mktemp(f"server-{request.param}")
    for url in _database(request.param, folder):
        srv = start_server(url, folder)
        try:
            yield srv
        finally:
            stop_server(srv)


# --------------------------------------------------------------------------------------------------
# No test leaves a process behind (issue 13: kill -9 of a worker left its capture child, and the
# multiprocessing resource tracker with it, running for minutes after the suite ended).

_LEFTOVER_MARKS = ("multiprocessing", "app.cli", "uvicorn", "yarn-margin")


def _proc_stat(pid: str) -> tuple[int, int] | None:
    """(parent pid, start time in clock ticks since boot) of a process, from /proc."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[1]), int(fields[19])


def _leftovers(since_ticks: int) -> list[tuple[int, str]]:
    """Processes of ours started during the session that are orphaned (adopted by init) and still run."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        stat = _proc_stat(entry.name)
        if stat is None or stat[0] != 1 or stat[1] < since_ticks:
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if any(mark in cmd for mark in _LEFTOVER_MARKS):
            out.append((int(entry.name), cmd.strip()))
    return out


_SESSION_START = _proc_stat("self")


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if _SESSION_START is None or not Path("/proc").is_dir():
        return
    if os.environ.get("PYTEST_XDIST_WORKER"):
        # Under pytest-xdist only the controller looks, after every worker has ended: a worker that finished
        # early would take another worker's children, orphaned for a moment by a test's kill -9, for leftovers.
        return
    deadline = time.monotonic() + 10.0  # children of the last test may still be on their way out
    left = _leftovers(_SESSION_START[1])
    while left and time.monotonic() < deadline:
        time.sleep(0.5)
        left = _leftovers(_SESSION_START[1])
    if left:
        for pid, _cmd in left:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
        listing = "\n".join(f"  {pid}: {cmd[:200]}" for pid, cmd in left)
        print(f"\nERROR: the tests left {len(left)} process(es) running (killed now):\n{listing}", file=sys.stderr)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
