"""Pure rules of the capture supervisor: when to restart a camera, how long to back off, when to report.

Kept as pure functions of (state, now) so that tests drive them with a fake clock (after Frigate's capture
watchdog: restart on "no frame for N s", report status only on change plus a heartbeat).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class Action(StrEnum):
    KEEP = "keep"  # frames are arriving, or the camera is still within its start-up grace
    RESTART = "restart"  # kill the capture process and open the camera again
    WAIT = "wait"  # backing off before the next attempt to open


@dataclass(frozen=True)
class Policy:
    frame_timeout_s: float = 10.0  # no frame for this long: the capture is stuck (unplugged, hung read)
    # A camera just opened may take this long for its first frame. A UVC camera gives its first MJPEG frame
    # within a few seconds; 10 s keeps a camera that never starts (every frame corrupt, a hung open) within
    # the 15 s in which /health/ready must show it (issue 13).
    startup_grace_s: float = 10.0
    backoff_base_s: float = 1.0
    backoff_max_s: float = 60.0
    heartbeat_s: float = 30.0


@dataclass(frozen=True)
class CaptureState:
    running: bool  # a capture process is up
    opened_at: float | None  # when it was (re)started
    last_frame_at: float | None
    failures: int  # consecutive failed starts (reset by a frame)
    last_attempt_at: float | None
    # The station the capture was asked for when it last failed (None: it failed before any was asked). A
    # replay that has no frame of a station fails there and nowhere else.
    failed_at_station: str | None = None


def backoff_s(failures: int, policy: Policy) -> float:
    """Exponential backoff: base, 2 base, 4 base, ... capped at backoff_max_s."""
    if failures <= 0:
        return 0.0
    return min(policy.backoff_base_s * 2 ** (failures - 1), policy.backoff_max_s)


def decide(state: CaptureState, now: float, policy: Policy, station: str | None = None) -> Action:
    """What the supervisor does now; ``station``: the one the worker is asking frames of.

    A failed camera waits out its backoff, unless the worker has moved on from the station it failed at:
    the backoff spares a camera that is gone from being opened again and again at one station, and a new
    station is one more attempt, at once. Without that, failures at one station (a replay without its
    frames, four attempts in 10 s) pushed the next attempt 8 s into the next station's visit, and on a
    loaded machine past its end: that station lost its readings to the one before.
    """
    if not state.running:
        if (state.failures > 0 and state.failed_at_station is not None and station is not None
                and station != state.failed_at_station):
            return Action.RESTART
        since = now - state.last_attempt_at if state.last_attempt_at is not None else float("inf")
        return Action.RESTART if since >= backoff_s(state.failures, policy) else Action.WAIT
    if state.last_frame_at is not None and (state.opened_at is None or state.last_frame_at >= state.opened_at):
        return Action.RESTART if now - state.last_frame_at > policy.frame_timeout_s else Action.KEEP
    started = state.opened_at if state.opened_at is not None else now
    return Action.RESTART if now - started > policy.startup_grace_s else Action.KEEP


def should_report(previous: str | None, current: str, last_report_at: float | None, now: float,
                  policy: Policy) -> bool:
    """Report on a change of status, and otherwise once per heartbeat."""
    if previous != current or last_report_at is None:
        return True
    return now - last_report_at >= policy.heartbeat_s
