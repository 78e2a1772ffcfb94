"""The ``yarn-margin`` command: calibrate, measure, build a template, run a demo.

Errors never end in a traceback: a bad input prints one clear message (as ``{"error": ...}`` on stdout
with ``--json``, else on stderr) and exits non-zero.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

import cv2
import numpy as np

from app.core.vision import draw
from app.core.vision.camera import StereoCalibration, load_calibration, save_calibration, split_side_by_side
from app.core.vision.errors import VisionError
from app.core.vision.imageio import IMAGE_SUFFIXES, read_image
from app.core.vision.localise import Roi, load_template, save_template, template_from_image
from app.core.vision.measure import METHODS, MeasureOptions, measure_stereo
from app.core.vision.trace import Trace
from app.core.vocabulary import Method
from app.settings import ServiceSettings, WorkerSettings
from worker.plan import PatrolPlan, load_plan

EXIT_OK, EXIT_INPUT, EXIT_USAGE = 0, 1, 2


class CommandError(Exception):
    """A problem with the command's input, reported without a traceback."""


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as JSON when the command line asked for ``--json``."""

    json_errors = False

    def error(self, message: str) -> NoReturn:
        if self.json_errors:
            print(json.dumps({"error": f"{self.prog}: {message}"}))
            sys.exit(EXIT_USAGE)
        super().error(message)


def _board(text: str) -> tuple[int, int]:
    try:
        cols, rows = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"board must be COLSxROWS inner corners, e.g. 9x6; got {text!r}") from exc
    if cols < 2 or rows < 2:
        raise argparse.ArgumentTypeError(f"board needs at least 2x2 inner corners; got {text!r}")
    return cols, rows


def _roi(text: str) -> Roi:
    try:
        return Roi.parse(text)
    except VisionError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from exc


def _range(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in text.replace("-", ",", 1).split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"range must be MIN,MAX in mm; got {text!r}") from exc
    return lo, hi


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a number; got {text!r}") from exc
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive; got {text!r}")
    return value


def build_parser() -> _Parser:
    parser = _Parser(prog="yarn-margin", description="Yarn Margin: yarn left on every bobbin, by binocular camera.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    cal = sub.add_parser("calibrate", help="stereo calibration from chessboard pairs (Zhang's method)")
    cal.add_argument("--pairs", required=True, type=Path,
                     help="folder of left*/right* image pairs, or of side-by-side frames")
    cal.add_argument("--board", type=_board, default=(9, 6), help="inner corners COLSxROWS (default 9x6)")
    cal.add_argument("--square-mm", type=_positive, required=True,
                     help="chessboard square size in mm (required: it sets the scale of every measurement)")
    cal.add_argument("--out", required=True, type=Path,
                     help="calibration file to write (OpenCV YAML); its folder must exist")
    cal.add_argument("--swap-halves", action="store_true", help="side-by-side frames carry the right eye on the left")

    meas = sub.add_parser("measure", help="measure the bobbins in one stereo frame")
    meas.add_argument("--calibration", required=True, type=Path,
                      help="calibration YAML, or a folder with intrinsics.yml + extrinsics.yml")
    src = meas.add_mutually_exclusive_group(required=True)
    src.add_argument("--frame", type=Path, help="one side-by-side frame (left eye in the left half)")
    src.add_argument("--left", type=Path, help="left image (with --right)")
    meas.add_argument("--right", type=Path, help="right image (with --left)")
    meas.add_argument("--swap-halves", action="store_true", help="the frame carries the right eye on the left")
    meas.add_argument("--roi", type=_roi, action="append", default=None, metavar="X,Y,W,H",
                      help="region of one spindle in the raw left image (repeat per spindle)")
    meas.add_argument("--method", choices=METHODS, default=Method.GEOMETRIC)
    meas.add_argument("--core-radius-mm", type=_positive, default=None,
                      help="core radius to use where the core tube does not show")
    meas.add_argument("--working-range-mm", type=_range, default=(540.0, 671.0), metavar="MIN,MAX",
                      help="recommended camera-to-axis distance (default 540,671, from the paper)")
    meas.add_argument("--template", type=Path, default=None, help="centroid-distance template JSON")
    meas.add_argument("--json", action="store_true", help="print exactly one JSON object")
    meas.add_argument("--debug", type=Path, default=None, metavar="DIR",
                      help="write a picture of what each ROI (or the whole frame) saw to DIR, also on failure")

    tpl = sub.add_parser("template", help="build a centroid-distance template from a reference image")
    tpl.add_argument("--image", required=True, type=Path)
    tpl.add_argument("--roi", type=_roi, default=None, metavar="X,Y,W,H")
    tpl.add_argument("--out", required=True, type=Path)

    demo = sub.add_parser("demo", help="render a synthetic HBVCAM frame of a creel and measure it")
    demo.add_argument("--seed", type=int, default=1)
    demo.add_argument("--json", action="store_true")
    demo.add_argument("--save", type=Path, default=None, metavar="DIR",
                      help="also write the frame (frame.jpg, side by side), both eyes (left.png, right.png) and the "
                      "simulated camera's calibration (calibration.yaml) to DIR, to try `measure` or POST /measure on")

    serve = sub.add_parser("serve", help="run the API service (settings from YARN_* variables)")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    serve.add_argument("--workers", type=int, default=1,
                       help="server processes (2 on a 2-core machine doubles the read throughput)")
    serve.add_argument("--demo", action="store_true",
                       help="the example shop with the simulated camera: layout, patrol plan, SQLite under ./data, "
                            "open reads, a fresh writer key")

    wrk = sub.add_parser("worker", help="run the capture worker alone against an API (settings from YARN_*)")
    wrk.add_argument("--plan", type=Path, default=None, help="patrol plan YAML (default YARN_PATROL)")
    wrk.add_argument("--api", default=None, help="API base URL (default YARN_API_URL)")
    wrk.add_argument("--worker-id", default=None, help="name in heartbeats (default YARN_WORKER_ID or host name)")
    wrk.add_argument("--queue", type=Path, default=None, help="durable queue file (default YARN_QUEUE_PATH)")
    wrk.add_argument("--patrols", type=int, default=None,
                     help="stop after this many patrols of a timer plan and deliver the queue (0: only deliver)")
    wrk.add_argument("--flush-s", type=_positive, default=10.0, help="seconds to deliver the queue when stopping")
    wrk.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])

    warm = sub.add_parser("warm-up", help="compile the edge kernels into numba's on-disk cache (once per install: "
                          "the README's quick start and the Dockerfile run it), or load them from it")
    warm.add_argument("--json", action="store_true", help="print exactly one JSON object")
    warm.add_argument("--quiet", action="store_true", help="print only where it cannot cache (as serve starts it)")

    db = sub.add_parser("db", help="database schema (Alembic migrations) for YARN_DATABASE_URL")
    db.add_argument("action", choices=["upgrade", "downgrade", "current"])
    db.add_argument("--revision", default=None, help="target revision (upgrade: head; downgrade: required)")

    keys = sub.add_parser("keys", help="API keys")
    keys.add_argument("action", choices=["new"])
    keys.add_argument("--role", choices=["reader", "writer", "admin"], required=True,
                      help="reader: GET only (the MES); writer: also measurements, replacements, /measure; "
                      "admin: also layout reload and worker retirement")
    return parser


# --------------------------------------------------------------------------------------------------

def _pairs_in(folder: Path, swap: bool) -> list[tuple[str, np.ndarray, np.ndarray]]:
    if not folder.is_dir():
        raise CommandError(f"--pairs: {folder} is not a folder")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    lefts = [p for p in files if p.name.lower().startswith("left")]
    views = []
    if lefts:
        for left in lefts:
            key = left.name[4:]
            right = next((p for p in files if p.name.lower().startswith("right") and p.name[5:] == key), None)
            if right is None:
                raise CommandError(f"--pairs: {left.name} has no matching right{key}")
            views.append((key.rsplit(".", 1)[0], read_image(str(left)), read_image(str(right))))
    else:
        for frame in files:
            left_img, right_img = split_side_by_side(read_image(str(frame)), swap=swap)
            views.append((frame.stem, left_img, right_img))
    if not views:
        raise CommandError(f"--pairs: no JPEG or PNG images in {folder}")
    return views


def _writable_file(path: Path, option: str) -> None:
    """A file this command can write: its folder exists and is writable, and it is not a folder itself."""
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise CommandError(f"{option} {path} is a folder; give a file name")
    if not folder.is_dir():
        raise CommandError(f"{option} {path}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise CommandError(f"{option} {path}: folder {folder} is not writable")


def cmd_calibrate(args: argparse.Namespace) -> int:
    from app.core.vision.calibrate import calibrate_stereo

    _writable_file(args.out, "--out")  # before the minutes of calibration, not after
    views = _pairs_in(args.pairs, args.swap_halves)
    print(f"calibrating from {len(views)} pairs in {args.pairs}, board {args.board[0]}x{args.board[1]}, "
          f"square {args.square_mm:g} mm", flush=True)
    result = calibrate_stereo(views, args.board, args.square_mm, progress=lambda line: print(line, flush=True))
    print("per-view stereo RMS reprojection error:")
    for v in result.views:
        rms = "   -   " if v.rms_px is None else f"{v.rms_px:7.3f}"
        print(f"  {v.name:>12}  {rms} px  {'used' if v.used else 'dropped: ' + v.reason}")
    used = sum(v.used for v in result.views)
    c = result.calibration
    print(f"overall stereo RMS {result.rms_px:.3f} px over {used} views "
          f"(left {result.left_rms_px:.3f} px, right {result.right_rms_px:.3f} px)")
    print(f"baseline {c.baseline_mm:.3f} mm, f = {c.M1[0, 0]:.1f} / {c.M2[0, 0]:.1f} px")
    save_calibration(c, args.out)
    print(f"wrote {args.out}")
    return EXIT_OK


def _load_pair(args: argparse.Namespace) -> tuple[np.ndarray, np.ndarray]:
    if args.frame is not None:
        if args.right is not None:
            raise CommandError("--right goes with --left, not with --frame")
        return split_side_by_side(read_image(str(args.frame)), swap=args.swap_halves)
    if args.right is None:
        raise CommandError("--left needs --right")
    return read_image(str(args.left)), read_image(str(args.right))


def _write_debug(folder: Path, traces: list[Trace], left: np.ndarray, right: np.ndarray, per_roi: bool) -> None:
    """One PNG per ROI (``roi-1.png`` ...) or ``frame.png`` for the whole frame; the path goes to stderr."""
    for i, trace in enumerate(traces, start=1):
        path = folder / (f"roi-{i}.png" if per_roi else "frame.png")
        if not cv2.imwrite(str(path), draw.render(trace, left, right)):
            raise CommandError(f"--debug: could not write {path}")
        print(f"debug picture: {path}", file=sys.stderr)


def cmd_measure(args: argparse.Namespace) -> int:
    calib: StereoCalibration = load_calibration(args.calibration)
    left, right = _load_pair(args)
    options = MeasureOptions(
        method=args.method, core_radius_mm=args.core_radius_mm, working_range_mm=args.working_range_mm,
        template=load_template(args.template) if args.template else None,
    )
    traces: list[Trace] | None = [] if args.debug is not None else None
    if args.debug is not None:
        try:
            args.debug.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise CommandError(f"--debug {args.debug}: cannot create the folder: {exc.strerror}") from exc
    try:
        result = measure_stereo(left, right, calib, rois=args.roi, options=options, traces=traces)
    finally:
        if traces is not None:
            _write_debug(args.debug, traces, left, right, bool(args.roi))
    if args.json:
        print(json.dumps(result.to_dict()))
        return EXIT_OK
    print(f"{len(result.bobbins)} bobbin(s), method {result.method}, {result.elapsed_ms:.1f} ms")
    print(f"{'#':>2} {'radius mm':>10} {'+-':>6} {'core mm':>8} {'source':>8} {'margin mm':>10} "
          f"{'distance mm':>12} {'score':>6}  flags")
    for i, b in enumerate(result.bobbins, start=1):
        core = "-" if b.core_radius_mm is None else f"{b.core_radius_mm:.2f}"
        margin = "-" if b.margin_mm is None else f"{b.margin_mm:.2f}"
        print(f"{i:>2} {b.radius_mm:>10.3f} {b.uncertainty_mm:>6.3f} {core:>8} {b.core_source or '-':>8} "
              f"{margin:>10} {b.distance_mm:>12.1f} {b.match_score:>6.3f}  {','.join(b.flags) or '-'}")
    return EXIT_OK


def cmd_template(args: argparse.Namespace) -> int:
    image = read_image(str(args.image))
    sequence = template_from_image(image, roi=args.roi)
    save_template(sequence, args.out, source=str(args.image))
    print(f"wrote template of {len(sequence)} samples to {args.out}")
    return EXIT_OK


def cmd_demo(args: argparse.Namespace) -> int:
    from app.simulation.synth import demo_scene, hbvcam_truth, render_stereo

    calib = hbvcam_truth()
    scene = demo_scene(args.seed)
    render = render_stereo(calib, scene)
    if args.save is not None:
        _save_demo(args.save, render.left, render.right, calib)
    result = measure_stereo(render.left, render.right, calib)
    if args.json:
        print(json.dumps({"truth_radius_mm": [b.package_radius_mm for b in scene.bobbins], **result.to_dict()}))
        return EXIT_OK
    print("Rendered a synthetic HBVCAM frame (3840x1080 side by side) of one creel and measured it:")
    for b in result.bobbins:
        truth = min(scene.bobbins, key=lambda t: float(np.linalg.norm(np.array(t.centre_mm) - b.center_mm)))
        core = "not visible" if b.core_radius_mm is None else f"{b.core_radius_mm:.2f} mm"
        margin = "-" if b.margin_mm is None else f"{b.margin_mm:.2f} mm"
        print(f"  bobbin at {b.distance_mm:6.1f} mm: radius {b.radius_mm:7.3f} +- {b.uncertainty_mm:.3f} mm "
              f"(true {truth.package_radius_mm:.3f}), core {core}, margin {margin}  {','.join(b.flags)}")
    print(f"measurement took {result.elapsed_ms:.1f} ms")
    return EXIT_OK


def _save_demo(folder: Path, left: np.ndarray, right: np.ndarray, calib: StereoCalibration) -> None:
    """The demo's frame as the camera gives it, both eyes, and the calibration to measure them with."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CommandError(f"--save {folder}: cannot create the folder: {exc.strerror}") from exc
    for name, image in (("frame.jpg", np.hstack([left, right])), ("left.png", left), ("right.png", right)):
        if not cv2.imwrite(str(folder / name), image, [cv2.IMWRITE_JPEG_QUALITY, 92]):
            raise CommandError(f"--save: could not write {folder / name}")
    save_calibration(calib, folder / "calibration.yaml")
    print(f"saved frame.jpg, left.png, right.png and calibration.yaml in {folder}", file=sys.stderr)


def demo_calibration(folder: Path) -> Path:
    """The simulated camera's calibration as a file (``serve --demo`` gives it to POST /measure)."""
    from app.simulation.synth import hbvcam_truth

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "demo-calibration.yaml"
    save_calibration(hbvcam_truth(), path)
    return path


def _examples() -> Path:
    folder = Path(__file__).resolve().parent / "examples"  # shipped inside the package
    if not (folder / "layout.yaml").is_file() or not (folder / "patrol.yaml").is_file():
        raise CommandError(f"--demo needs the example files in {folder} (the package is incomplete: reinstall it)")
    return folder


def _demo_settings(service: ServiceSettings, worker: WorkerSettings) -> tuple[ServiceSettings, WorkerSettings]:
    """The demo's settings: the example shop and patrol plan, open reads, the schema upgraded at start and
    ``POST /measure`` measuring with the simulated camera's calibration, except where the environment (or
    the settings file) says otherwise; the worker key is always a fresh one, made by ``_with_worker_key``."""
    examples = _examples()
    service_demo: dict[str, object] = {"layout": examples / "layout.yaml", "public_read": True,
                                       "auto_upgrade": True}
    if "calibration" not in service.given():
        service_demo["calibration"] = demo_calibration(Path("data"))
    # Keywords, not a dict literal: these are settings' names (WorkerSettings.patrol), not the vocabulary's words.
    worker_demo: dict[str, object] = dict(layout=examples / "layout.yaml", patrol=examples / "patrol.yaml",
                                          worker_id="demo-robot")
    service = ServiceSettings.load(**{k: v for k, v in service_demo.items() if k not in service.given()})
    worker = WorkerSettings.load(**{k: v for k, v in worker_demo.items() if k not in worker.given()},
                                 worker_key=None)
    return service, worker


def _with_worker_key(service: ServiceSettings, worker: WorkerSettings) -> tuple[ServiceSettings, WorkerSettings]:
    """The worker that ``serve`` starts needs a writer key: ``YARN_WORKER_KEY``, or a fresh one, whose entry
    is added to the API's keys for this run only (it is printed, never stored)."""
    import secrets

    from app.settings import ApiKey, hash_key

    if worker.worker_key:
        return service, worker
    key = secrets.token_urlsafe(24)
    service_given = {k: getattr(service, k) for k in service.model_fields_set}
    worker_given = {k: getattr(worker, k) for k in worker.model_fields_set}
    service = ServiceSettings.load(**{**service_given,
                                      "api_keys": [*service.api_keys, ApiKey(role="writer", sha256=hash_key(key))]})
    return service, WorkerSettings.load(**{**worker_given, "worker_key": key})


class _Terminated(Exception):
    """SIGTERM reached `serve`: uvicorn has shut down and passed the signal on."""


def _raise_terminated(_signum: int, _frame: object) -> None:
    raise _Terminated


def cmd_serve(args: argparse.Namespace) -> int:
    import logging
    import signal
    import subprocess

    from app.lifeline import die_with_parent, die_with_parent_gently

    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if args.workers < 1:
        raise CommandError("--workers must be at least 1")
    service, worker_settings = ServiceSettings.load(), WorkerSettings.load()
    if args.demo:
        service, worker_settings = _demo_settings(service, worker_settings)
    plan: PatrolPlan | None = None
    warm_up: subprocess.Popen[bytes] | None = None
    if worker_settings.patrol is not None:
        plan = _checked_plan(worker_settings.patrol, worker_settings.layout)
        service, worker_settings = _with_worker_key(service, worker_settings)
        # The worker's first station needs the edge kernels. On a new install they compile (5-7 s of a core):
        # start that now, beside the API's imports and the worker's start; the worker waits on its lock and loads
        # them (app/kernel_cache.py). With the cache warm nothing is started.
        from app import kernel_cache

        if not kernel_cache.cached():
            warm_up = subprocess.Popen([sys.executable, "-m", "app.kernel_cache"],
                                       preexec_fn=die_with_parent if sys.platform == "linux" else None)
    from app.main import create_app

    app = create_app(service)  # settings, schema and layout are checked here, before the port opens
    worker: subprocess.Popen[bytes] | None = None
    if plan is not None and worker_settings.patrol is not None:
        host = "127.0.0.1" if args.host in ("0.0.0.0", "::", "localhost") else args.host
        cmd = [sys.executable, "-m", "app.cli", "worker", "--api", f"http://{host}:{args.port}",
               "--log-level", args.log_level]
        # The worker's settings, as validated here, travel in its own environment (not this process's).
        env = {**os.environ, **worker_settings.environment()}
        worker = subprocess.Popen(cmd, env=env,
                                  preexec_fn=die_with_parent_gently if sys.platform == "linux" else None)
        print(f"worker started (pid {worker.pid}): {len(plan.stations)} stations, camera {plan.camera.source}",
              flush=True)
    if args.demo:
        print(f"Yarn Margin demo: the shop page http://{args.host}:{args.port}/ui (reads need no key; JSON: "
              "/dashboard)\n"
              f"writer key for POST requests (X-API-Key): {worker_settings.worker_key}", flush=True)
    # uvicorn re-raises the SIGTERM it shut down on once it is done; with the default handler that would
    # end this process before the finally block could stop the worker (found orphaned workers this way).
    signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        _run_server(app, service, args)
    except _Terminated:
        pass
    finally:
        if worker is not None and worker.poll() is None:
            worker.terminate()  # SIGTERM: the worker flushes its queue and exits
            try:
                worker.wait(timeout=30)
            except subprocess.TimeoutExpired:
                worker.kill()
        if warm_up is not None and warm_up.poll() is None:
            warm_up.kill()  # a cache entry is written whole or not at all (numba writes, then renames)
        if warm_up is not None:
            warm_up.wait()
    return EXIT_OK


SERVER_HEALTHCHECK_S = 60
"""How long uvicorn's supervisor waits for a server process to answer before it kills and restarts it."""


def _run_server(app: object, settings: ServiceSettings, args: argparse.Namespace) -> None:
    """uvicorn on ``app``; with ``--workers N``, N server processes, each building its app from ``settings``.

    uvicorn's own ``run(..., workers=N)`` accepts only an import string, whose module would read its settings
    from the environment again, without what this command decided (the demo's layout, the worker's key).
    So the processes are started by uvicorn's supervisor with a factory that carries the validated settings:
    the supervisor pickles its config into each spawned process.

    A spawned process answers the supervisor's health check only once it has imported the app (numpy, OpenCV,
    SQLAlchemy): several seconds on a loaded 2-core box, where uvicorn's default 5 s had the supervisor kill a
    process still starting (seen in CI). Hence ``SERVER_HEALTHCHECK_S``."""
    import functools

    import uvicorn
    from uvicorn.supervisors import Multiprocess

    from app.main import create_app

    if args.workers == 1:
        uvicorn.run(app, host=args.host, port=args.port, log_level=args.log_level)  # type: ignore[arg-type]
        return
    config = uvicorn.Config(functools.partial(create_app, settings), factory=True, host=args.host, port=args.port,
                            log_level=args.log_level, workers=args.workers,
                            timeout_worker_healthcheck=SERVER_HEALTHCHECK_S)
    Multiprocess(config, sockets=[config.bind_socket()]).run()


def _checked_plan(plan_path: Path, layout_path: Path | None) -> PatrolPlan:
    """The patrol plan, its calibrations read, and (when a layout is known) every spindle in the layout."""
    from app.layout import load_layout

    plan = load_plan(plan_path)
    plan.calibrations()
    if layout_path is not None:
        known = load_layout(layout_path).spindles
        unknown = sorted({s for s in plan.spindle_ids() if s not in known})
        if unknown:
            raise CommandError(f"{plan_path}: spindle(s) not in the layout {layout_path}: {', '.join(unknown[:10])}")
    return plan


def cmd_worker(args: argparse.Namespace) -> int:
    import logging
    import socket

    from worker.runner import Worker

    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    logging.getLogger("httpx").setLevel(logging.WARNING)  # one line per request is noise; the sender logs changes
    settings = WorkerSettings.load()
    plan_path = args.plan or settings.patrol
    if plan_path is None:
        raise CommandError("no patrol plan: give --plan FILE or set YARN_PATROL")
    if args.patrols is not None and args.patrols < 0:
        raise CommandError("--patrols must be 0 or more")
    plan = _checked_plan(plan_path, settings.layout)
    worker_id = args.worker_id or settings.worker_id or socket.gethostname().split(".")[0] or "worker"
    if settings.worker_key is None:
        logging.getLogger("yarn_margin.worker").warning(
            "YARN_WORKER_KEY is not set: the API will refuse the measurements unless it accepts them without a key")
    worker = Worker.assemble(plan, args.api or settings.api_url, settings.worker_key, worker_id,
                             args.queue or settings.queue_path, patrols=args.patrols, flush_s=args.flush_s,
                             measure_processes=settings.measure_processes)
    return worker.run()


def cmd_db(args: argparse.Namespace) -> int:
    from app.db import migrate
    from app.db.engine import make_engine

    url = ServiceSettings.load().database_url
    if args.action == "upgrade":
        migrate.upgrade(url, args.revision or "head")
    elif args.action == "downgrade":
        if not args.revision:
            raise CommandError("db downgrade needs --revision (e.g. base)")
        migrate.downgrade(url, args.revision)
    engine = make_engine(url)
    try:
        print(f"schema revision: {migrate.current_revision(engine) or '(empty)'} (head {migrate.head_revision(url)})")
    finally:
        engine.dispose()
    return EXIT_OK


def cmd_warm_up(args: argparse.Namespace) -> int:
    from app import kernel_cache

    folder = kernel_cache.cache_path()
    if not kernel_cache.writable(folder):
        raise CommandError(f"numba's cache folder {folder} is not writable: every process would compile the edge "
                           "kernels again (5-7 s each); set NUMBA_CACHE_DIR to a folder this user can write")
    done = kernel_cache.warm_up()
    if args.json:
        print(json.dumps({"compiled": done.compiled, "loaded": done.loaded, "seconds": round(done.seconds, 2),
                          "waited_s": round(done.waited_s, 2), "cache_path": str(done.cache_path)}))
    elif not args.quiet:
        print(done.describe())
    return EXIT_OK


def cmd_keys(args: argparse.Namespace) -> int:
    import secrets

    from app.settings import hash_key

    key = secrets.token_urlsafe(32)
    print(f"key:   {key}")
    print(f"entry: {args.role}:{hash_key(key)}")
    print("Give the key to the client; add the entry to YARN_API_KEYS (comma-separated). The key is not stored.")
    return EXIT_OK


COMMANDS = {"calibrate": cmd_calibrate, "measure": cmd_measure, "template": cmd_template, "demo": cmd_demo,
            "serve": cmd_serve, "worker": cmd_worker, "db": cmd_db, "keys": cmd_keys,
            "warm-up": cmd_warm_up}


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    want_json = "--json" in argv
    _Parser.json_errors = want_json
    args = parser.parse_args(argv)
    from app.db.migrate import SchemaError
    from app.layout import LayoutError
    from app.settings import SettingsError
    from worker.plan import PlanError

    try:
        return COMMANDS[args.command](args)
    except (VisionError, CommandError, SettingsError, SchemaError, LayoutError, PlanError) as exc:
        if want_json:
            print(json.dumps({"error": str(exc)}))
        else:
            print(f"yarn-margin {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT


if __name__ == "__main__":
    sys.exit(main())
