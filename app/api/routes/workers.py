"""Capture workers report here: camera state, last frame, queue length, last station, recent errors."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated

from fastapi import APIRouter, Path
from sqlalchemy.exc import IntegrityError

from app.api.deps import Reader, SessionDep, SettingsDep, Writer, refuse_clock_ahead
from app.schemas import WorkerHeartbeatCreate, WorkerPublic
from app.store import record_heartbeat, workers

router = APIRouter(tags=["workers"])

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
    return WorkerPublic.model_validate(row, from_attributes=True)


@router.get("/workers", response_model=list[WorkerPublic])
def list_workers(session: SessionDep, _caller: Reader) -> list[WorkerPublic]:
    return [WorkerPublic.model_validate(w, from_attributes=True) for w in workers(session)]
