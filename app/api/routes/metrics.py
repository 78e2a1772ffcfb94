"""Prometheus metrics, in a registry of the app's own (several apps in one process never collide)."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime

from fastapi import APIRouter, Request, Response
from prometheus_client import CONTENT_TYPE_LATEST, CollectorRegistry, Counter, Gauge, Histogram, generate_latest

from app.api.deps import SessionDep
from app.core.camera_health import camera_problem
from app.store import camera_report, workers

router = APIRouter(tags=["metrics"])


@dataclass
class Metrics:
    registry: CollectorRegistry
    requests: Counter
    latency: Histogram
    measurements_stored: Counter
    measure_failures: Counter
    frame_age: Gauge
    camera_ok: Gauge
    frames: Gauge
    skipped: Gauge
    restarts: Gauge

    @classmethod
    def create(cls) -> Metrics:
        reg = CollectorRegistry()
        return cls(
            registry=reg,
            requests=Counter("yarn_http_requests_total", "HTTP requests", ["method", "route", "status"], registry=reg),
            latency=Histogram("yarn_http_request_seconds", "HTTP request latency", ["route"], registry=reg,
                              buckets=(0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10)),
            measurements_stored=Counter("yarn_measurements_stored_total", "measurements stored", registry=reg),
            measure_failures=Counter("yarn_measure_failures_total", "POST /measure failures", ["reason"],
                                     registry=reg),
            frame_age=Gauge("yarn_camera_frame_age_seconds", "age of each worker's last good camera frame (since "
                            "its start where it never had one)", ["worker"], registry=reg),
            camera_ok=Gauge("yarn_worker_camera_ok", "1 where the worker's camera gives fresh frames (the rule of "
                            "/health/ready), else 0", ["worker"], registry=reg),
            frames=Gauge("yarn_worker_frames", "good frames the worker handed over since its start", ["worker"],
                         registry=reg),
            skipped=Gauge("yarn_worker_frames_skipped", "frames the worker skipped since its start, by reason",
                          ["worker", "reason"], registry=reg),
            restarts=Gauge("yarn_worker_capture_restarts", "capture restarts by the watchdog since the worker's start",
                           ["worker"], registry=reg),
        )


@router.get("/metrics", include_in_schema=False)
def metrics(request: Request, session: SessionDep) -> Response:
    m: Metrics = request.app.state.metrics
    settings = request.app.state.settings
    now = datetime.now(UTC)
    beats = workers(session)
    # The gauges hold the workers that report now: a retired worker's series go.
    for gauge in (m.frame_age, m.camera_ok, m.frames, m.skipped, m.restarts):
        gauge.clear()
    for beat in beats:
        report = camera_report(beat)
        since = report.last_frame_at or report.started_at or report.reported_at
        m.frame_age.labels(beat.worker_id).set((now - since).total_seconds())
        ok = camera_problem(report, now, settings.worker_frame_max_age_s) is None
        m.camera_ok.labels(beat.worker_id).set(1.0 if ok else 0.0)
        m.frames.labels(beat.worker_id).set(beat.frames or 0)
        m.restarts.labels(beat.worker_id).set(beat.restarts or 0)
        for reason, count in (beat.skipped or {}).items():
            m.skipped.labels(beat.worker_id, reason).set(count)
    return Response(generate_latest(m.registry), media_type=CONTENT_TYPE_LATEST)
