"""The capture supervisor's pure rules, driven by a fake clock."""

from __future__ import annotations

from worker.watchdog import Action, CaptureState, Policy, backoff_s, decide, should_report

P = Policy(frame_timeout_s=10, startup_grace_s=15, backoff_base_s=1, backoff_max_s=60, heartbeat_s=30)


def test_frames_keep_it_running_and_silence_restarts_it() -> None:
    s = CaptureState(running=True, opened_at=0.0, last_frame_at=100.0, failures=0, last_attempt_at=0.0)
    assert decide(s, 105.0, P) == Action.KEEP
    assert decide(s, 110.1, P) == Action.RESTART  # no frame for more than 10 s: unplugged or hung read


def test_startup_grace_before_the_first_frame() -> None:
    s = CaptureState(running=True, opened_at=50.0, last_frame_at=20.0, failures=1, last_attempt_at=50.0)
    assert decide(s, 60.0, P) == Action.KEEP  # an old frame from before the restart does not count
    assert decide(s, 65.1, P) == Action.RESTART


def test_exponential_backoff_while_the_camera_is_gone() -> None:
    assert [backoff_s(n, P) for n in range(0, 9)] == [0, 1, 2, 4, 8, 16, 32, 60, 60]
    down = CaptureState(running=False, opened_at=None, last_frame_at=None, failures=4, last_attempt_at=100.0)
    assert decide(down, 107.9, P) == Action.WAIT
    assert decide(down, 108.0, P) == Action.RESTART


def test_report_on_change_and_heartbeat() -> None:
    assert should_report(None, "streaming", None, 0.0, P)
    assert not should_report("streaming", "streaming", 0.0, 29.0, P)
    assert should_report("streaming", "streaming", 0.0, 30.0, P)
    assert should_report("streaming", "reconnecting", 0.0, 1.0, P)
