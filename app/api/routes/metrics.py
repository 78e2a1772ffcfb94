"""Prometheus metrics, in a registry of the app's own (several apps in one process never collide)."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime

from fastapi import APIRouter, Request, Response
from prometheus_client import CONTENT_TYPE_LATEST, CollectorRegistry, Counter, Gauge, Histogram, generate_latest

from app.store import as_utc, workers

router = APIRouter(tags=["metrics"])


@dataclass
class Metrics:
    registry: CollectorRegistry
    requests: Counter
    latency: Histogram
    measurements_stored: Counter
    measure_failures: Counter
    frame_age: Gauge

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
            frame_age=Gauge("yarn_camera_frame_age_seconds", "age of each worker's last camera frame", ["worker"],
                            registry=reg),
        )


@router.get("/metrics", include_in_schema=False)
def metrics(request: Request) -> Response:
    m: Metrics = request.app.state.metrics
    now = datetime.now(UTC)
    with request.app.state.sessionmaker() as session:
        for beat in workers(session):
            if beat.last_frame_at is not None:
                m.frame_age.labels(beat.worker_id).set((now - as_utc(beat.last_frame_at)).total_seconds())
    return Response(generate_latest(m.registry), media_type=CONTENT_TYPE_LATEST)
