"""Worker throughput end to end: frames per second through decode, measure 4 bobbins, fuse and queue.

    .venv/bin/python -m bench.worker_fps [--frames 60] [--per-station 5]

A 3840x1080 MJPG AVI of a station with four bobbins (two creel columns of two stacked bobbins, distinct
sensor noise per frame) is written with cv2.VideoWriter, then replayed through the worker's own code
path: the capture child process decodes it (``worker.capture``), the measuring processes measure the four
ROIs of every frame (``worker.measuring``, ``--measure-processes``; 1: the main process, ``measure_rois``), the
main process fuses per station and puts the readings into a real durable queue.
Also timed apart: decoding alone (``cv2.VideoCapture.read``) and measuring alone, on one thread each.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import yaml

from app.core.vision.camera import save_calibration, split_side_by_side
from app.core.vision.localise import Roi
from app.core.vision.measure import measure_rois
from app.simulation.synth import Bobbin, Imaging, Scene, bobbin_roi, hbvcam_truth, render_stereo

RADII = [(-185.0, -100.0, 72.0), (-185.0, 100.0, 55.0), (190.0, -100.0, 80.0), (190.0, 100.0, 40.0)]


def _station(distance_mm: float = 640.0) -> tuple[Scene, list[Bobbin]]:
    bobbins = [Bobbin((x, y, distance_mm), r, 150.0, 19.0, 190.0) for x, y, r in RADII]
    return Scene(bobbins=bobbins, clutter=0.5, uneven_light=0.1, seed=3), bobbins


def _write(folder: Path, frames: int) -> tuple[Path, list[list[int]]]:
    cal = hbvcam_truth()
    scene, bobbins = _station()
    base = render_stereo(cal, scene, Imaging(supersample=2, noise_sigma=0.0, jpeg_quality=None)).side_by_side()
    rng = np.random.default_rng(0)
    path = folder / "station.avi"
    writer = cv2.VideoWriter(str(path), cv2.CAP_OPENCV_MJPEG, cv2.VideoWriter.fourcc(*"MJPG"), 30.0,
                             (base.shape[1], base.shape[0]))
    for _ in range(frames):
        writer.write(np.clip(base + rng.normal(0, 2.0, base.shape), 0, 255).astype(np.uint8))
    writer.release()
    # Every frame is the one station's (the replay's station manifest, worker.sources.read_manifest).
    path.with_name(path.name + ".stations.json").write_text(json.dumps({"frames": ["S1"] * frames}))
    rois = [list(bobbin_roi(b, cal, margin_px=30, radius_mm=b.package_radius_mm + 15)) for b in bobbins]
    save_calibration(cal, folder / "calib.yaml")
    return path, rois


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--per-station", type=int, default=5)
    parser.add_argument("--measure-processes", type=int, default=None,
                        help="measuring processes (YARN_MEASURE_PROCESSES; default: its default, one per core)")
    args = parser.parse_args()
    from app.settings import WorkerSettings

    processes = args.measure_processes or WorkerSettings.model_fields["measure_processes"].get_default(
        call_default_factory=True)
    from worker.plan import load_plan
    from worker.runner import Worker

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        avi, rois = _write(folder, args.frames)
        # Decoding alone.
        cap = cv2.VideoCapture(str(avi))
        t0 = time.perf_counter()
        decoded = []
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            decoded.append(frame)
        decode_s = (time.perf_counter() - t0) / len(decoded)
        # Measuring alone.
        cal = hbvcam_truth()
        times = []
        for frame in decoded[:10]:
            left, right = split_side_by_side(frame)
            t0 = time.perf_counter()
            outcomes = measure_rois(left, right, cal, [Roi(*r) for r in rois])
            times.append(time.perf_counter() - t0)
        measured = [getattr(o, "radius_mm", None) for o in outcomes]
        # End to end through the worker.
        plan_doc = {"camera": {"id": "bench", "source": "replay", "replay_path": str(avi), "settle_frames": 0},
                    "calibration": "calib.yaml", "trigger": {"mode": "timer", "interval_s": 0},
                    "fusion": {"frames": args.per_station, "min_frames": 2},
                    "stations": [{"id": "S1", "spindles": [{"spindle": f"B{i}", "roi": r}
                                                           for i, r in enumerate(rois)]}]}
        (folder / "plan.yaml").write_text(yaml.safe_dump(plan_doc))
        worker = Worker.assemble(load_plan(folder / "plan.yaml"), "http://127.0.0.1:9", None, "bench",
                                 folder / "queue.db", measure_processes=processes)
        worker.capture.start()
        worker._start_measuring()
        if worker.measurer is not None:
            worker.measurer.wait_ready(120)
        station = worker.plan.stations[0]
        worker.run_station(station)  # warm-up: process start, first decode
        stations = max(1, args.frames // args.per_station - 1)
        t0 = time.perf_counter()
        queued = sum(worker.run_station(station) for _ in range(stations))
        e2e_s = (time.perf_counter() - t0) / (stations * args.per_station)
        worker.capture.stop()
        if worker.measurer is not None:
            worker.measurer.stop()
        worker.queue.close()
    result = {
        "date": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "measure_processes": processes if worker.measurer is not None or processes == 1 else "1 (fell back)",
        "frames_end_to_end": stations * args.per_station, "readings_queued": queued,
        "fps_end_to_end": round(1 / e2e_s, 2), "ms_per_frame_end_to_end": round(e2e_s * 1000, 1),
        "ms_decode_per_frame": round(decode_s * 1000, 1),
        "ms_measure_4_bobbins_median": round(statistics.median(times) * 1000, 1),
        "fps_camera": 30, "radii_truth_mm": [r for _, _, r in RADII], "radii_measured_mm": measured,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
