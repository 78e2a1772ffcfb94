"""Capture workers report here: camera state, last frame, queue length, last station, recent errors."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated

from fastapi import APIRouter, Path
from sqlalchemy.exc import IntegrityError

from app.api.deps import Admin, Reader, SessionDep, SettingsDep, Writer, refuse_clock_ahead
from app.api.errors import Problem, problem_responses
from app.contract import WorkerHeartbeatCreate
from app.core.camera_health import camera_problem
from app.db.models import WorkerHeartbeat
from app.schemas import WorkerPublic
from app.settings import ServiceSettings
from app.store import camera_report, record_heartbeat, retire_worker, workers

router = APIRouter(tags=["workers"], responses=problem_responses(400, 401, 403, 404, 413, 422, 503))

WorkerId = Annotated[str, Path(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.:-]+$")]


@router.post("/workers/{worker_id}/heartbeat", response_model=WorkerPublic)
def post_heartbeat(worker_id: WorkerId, beat: WorkerHeartbeatCreate, session: SessionDep, settings: SettingsDep,
                   _caller: Writer) -> WorkerPublic:
    """Replace the worker's last report; the dashboard and ``/health/ready`` read it. A last frame stamped
    more than YARN_MAX_CLOCK_AHEAD_S ahead of the server clock is a 422 (it would keep readiness green)."""
    now = datetime.now(UTC)
    refuse_clock_ahead(settings, now, [("last_frame_at", beat.last_frame_at)])
    try:
        row = record_heartbeat(session, worker_id, beat, now)
    except IntegrityError:  # its first report raced another one: the row exists now
        session.rollback()
        row = record_heartbeat(session, worker_id, beat, now)
    return _public(row, settings, now)


def _public(row: WorkerHeartbeat, settings: ServiceSettings, now: datetime) -> WorkerPublic:
    out = WorkerPublic.model_validate(row, from_attributes=True)
    return out.model_copy(update={"skipped": dict(row.skipped or {}),
                                  "camera_problem": camera_problem(camera_report(row), now,
                                                                   settings.worker_frame_max_age_s)})


@router.get("/workers", response_model=list[WorkerPublic])
def list_workers(session: SessionDep, settings: SettingsDep, _caller: Reader) -> list[WorkerPublic]:
    """Every worker's last report, with what ``/health/ready`` says of its camera."""
    now = datetime.now(UTC)
    return [_public(w, settings, now) for w in workers(session)]


@router.delete("/workers/{worker_id}", status_code=204)
def delete_worker(worker_id: WorkerId, session: SessionDep, _caller: Admin) -> None:
    """Retire a worker taken out of service: its record goes, and with it from ``/health/ready`` and
    ``/metrics``. A worker that reports again is back. 404 for a worker that has no record."""
    if not retire_worker(session, worker_id):
        raise Problem(404, "Not found", f"worker {worker_id!r} has no record (GET /workers lists them)",
                      field="worker_id", kind="unknown-worker")
