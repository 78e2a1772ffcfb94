"""Is a worker's camera giving fresh frames? The rule /health/ready, /metrics and GET /workers share (issue 13).

Pure: a heartbeat's fields and the time in, a sentence out (None: healthy). A worker's camera is at fault
when its capture says so (``failed``: it cannot be opened or read; ``stalled``: no good frame within the
watchdog's timeout, which is how a frozen camera shows, as its frames are skipped), when its last good frame
is older than the limit, or when it has had no good frame at all for longer than the limit since it
started (a missing device, or every frame corrupt). The states are posted the moment they change, so a
fault shows as soon as the watchdog sees it (10-15 s by default), not only once a frame has aged.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

from app.core.vocabulary import CameraState

FAULT_STATES: dict[str, str] = {CameraState.FAILED: "cannot be opened or read",
                                CameraState.STALLED: "gives no good frame (frozen, hung or dead)"}


@dataclass(frozen=True)
class CameraReport:
    worker_id: str
    camera_state: str
    last_frame_at: datetime | None  # aware (UTC)
    started_at: datetime | None
    reported_at: datetime
    last_error: str | None = None


def camera_problem(report: CameraReport, now: datetime, max_age_s: float) -> str | None:
    """Why this worker's camera is not giving fresh frames, or None."""
    who = f"worker {report.worker_id}'s camera"
    if report.camera_state in FAULT_STATES:
        detail = f": {report.last_error}" if report.last_error else ""
        return f"{who} {FAULT_STATES[report.camera_state]} ({report.camera_state}){detail}"
    if report.last_frame_at is not None:
        age = (now - report.last_frame_at).total_seconds()
        if age > max_age_s:
            return f"{who}: the last good frame is {age:.0f} s old (limit {max_age_s:.0f} s)"
        return None
    since = report.started_at or report.reported_at
    waited = (now - since).total_seconds()
    if waited > max_age_s:
        return f"{who} has given no good frame in the {waited:.0f} s since the worker started (limit {max_age_s:.0f} s)"
    return None
