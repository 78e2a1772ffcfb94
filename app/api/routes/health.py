"""Liveness and readiness."""

from __future__ import annotations

from datetime import UTC, datetime

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from sqlalchemy import text

from app.api.deps import SettingsDep
from app.api.errors import problem_response
from app.db.migrate import SchemaError, check_at_head
from app.store import as_utc, workers

router = APIRouter(tags=["health"])


@router.get("/health")
def health() -> dict[str, str]:
    """Liveness: the process answers."""
    return {"status": "ok"}


@router.get("/health/ready", response_model=None)
def ready(request: Request, settings: SettingsDep) -> JSONResponse | dict[str, object]:
    """Readiness: a real query, the schema at head, a layout, and a fresh camera frame once a worker reports."""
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
        if beat.last_frame_at is None:
            continue
        age = (now - as_utc(beat.last_frame_at)).total_seconds()
        if age > settings.worker_frame_max_age_s:
            return problem_response(
                503, "Not ready", f"camera: worker {beat.worker_id}'s last frame is {age:.0f} s old "
                f"(limit {settings.worker_frame_max_age_s:.0f} s)", kind="not-ready", extra={"failing": "camera"})
    checks["camera"] = "ok" if beats else "no worker has reported"
    return {"status": "ready", "checks": checks}
