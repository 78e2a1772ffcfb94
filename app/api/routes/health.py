"""Liveness and readiness."""

from __future__ import annotations

from datetime import UTC, datetime

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from sqlalchemy import text

from app.api.deps import SettingsDep
from app.api.errors import problem_response
from app.camera_health import camera_problem
from app.db.migrate import SchemaError, check_at_head
from app.store import camera_report, workers

router = APIRouter(tags=["health"])


@router.get("/health")
def health() -> dict[str, str]:
    """Liveness: the process answers."""
    return {"status": "ok"}


@router.get("/health/ready", response_model=None)
def ready(request: Request, settings: SettingsDep) -> JSONResponse | dict[str, object]:
    """Readiness: a real query, the schema at head, a layout, and every reporting worker's camera giving fresh
    frames (``app.camera_health``: failed, stalled, a stale last frame, or none since the worker started)."""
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
    with request.app.state.sessionmaker() as session:
        beats = workers(session)
    now = datetime.now(UTC)
    for beat in beats:
        problem = camera_problem(camera_report(beat), now, settings.worker_frame_max_age_s)
        if problem is not None:
            return problem_response(503, "Not ready", f"camera: {problem}", kind="not-ready",
                                    extra={"failing": "camera", "worker": beat.worker_id})
    checks["camera"] = "ok" if beats else "no worker has reported"
    return {"status": "ready", "checks": checks}
