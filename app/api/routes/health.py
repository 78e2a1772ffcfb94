"""Liveness and readiness."""

from __future__ import annotations

from datetime import UTC, datetime

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from sqlalchemy import text

from app.api.deps import SessionDep, SettingsDep
from app.api.errors import problem_response, problem_responses
from app.core.camera_health import camera_problem
from app.db.migrate import SchemaError, check_at_head
from app.db.models import WorkerHeartbeat
from app.store import camera_report, workers

router = APIRouter(tags=["health"], responses=problem_responses(503))


@router.get("/health")
def health() -> dict[str, str]:
    """Liveness: the process answers."""
    return {"status": "ok"}


@router.get("/health/ready", response_model=None)
def ready(request: Request, settings: SettingsDep, session: SessionDep, cameras: bool = True
          ) -> JSONResponse | dict[str, object]:
    """Readiness: a real query, the schema at head, a layout, and every reporting worker's camera giving fresh
    frames (``app.core.camera_health``: failed, stalled, a stale last frame, or none since the worker started).

    ``cameras=false``: the service alone (the API container's health check: a stalled camera is the
    worker's problem, and the MES read still works)."""
    checks: dict[str, str] = {}
    engine = request.app.state.engine
    try:
        with engine.connect() as conn:
            conn.execute(text("SELECT 1"))
        checks["database"] = "ok"
    except Exception as exc:  # the database being down is exactly what this endpoint reports
        return problem_response(503, "Not ready", f"database: {type(exc).__name__}: {exc}", kind="not-ready",
                                extra={"failing": "database"})
    try:
        check_at_head(engine, settings.database_url)
        checks["schema"] = "ok"
    except SchemaError as exc:
        return problem_response(503, "Not ready", f"schema: {exc}", kind="not-ready", extra={"failing": "schema"})
    if request.app.state.layout is None:
        return problem_response(503, "Not ready", "layout: no shop layout loaded (YARN_LAYOUT)", kind="not-ready",
                                extra={"failing": "layout"})
    checks["layout"] = "ok"
    if not cameras:
        checks["camera"] = "not checked (cameras=false)"
        return {"status": "ready", "checks": checks, "workers": []}
    beats = workers(session)
    now = datetime.now(UTC)
    summaries = [_camera_summary(beat, now, settings.worker_frame_max_age_s) for beat in beats]
    for beat, summary in zip(beats, summaries, strict=True):
        if summary["problem"] is not None:
            return problem_response(503, "Not ready", f"camera: {summary['problem']}", kind="not-ready",
                                    extra={"failing": "camera", "worker": beat.worker_id, "workers": summaries})
    checks["camera"] = "ok" if beats else "no worker has reported"
    return {"status": "ready", "checks": checks, "workers": summaries}


def _camera_summary(beat: WorkerHeartbeat, now: datetime, max_age_s: float) -> dict[str, object]:
    """What readiness says of one worker's camera: its state, the age of its last good frame (None: it never
    had one), its counters since the worker started, and the problem, if any (``app.core.camera_health``)."""
    report = camera_report(beat)
    age = None if report.last_frame_at is None else round((now - report.last_frame_at).total_seconds(), 1)
    return {"worker_id": beat.worker_id, "camera_state": beat.camera_state, "last_frame_age_s": age,
            "frames": beat.frames or 0, "skipped": dict(beat.skipped or {}), "restarts": beat.restarts or 0,
            "problem": camera_problem(report, now, max_age_s)}
