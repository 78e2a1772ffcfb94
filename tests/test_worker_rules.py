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


def test_a_new_station_is_one_more_attempt_at_once() -> None:
    failed = CaptureState(running=False, opened_at=None, last_frame_at=None, failures=4, last_attempt_at=100.0,
                          failed_at_station="M1-A")
    assert decide(failed, 101.0, P, "M1-A") == Action.WAIT  # still at the station it failed at: back off
    assert decide(failed, 101.0, P, "M1-B") == Action.RESTART  # moved on: the failure may have been M1-A's
    at_open = CaptureState(running=False, opened_at=None, last_frame_at=None, failures=4, last_attempt_at=100.0)
    assert decide(at_open, 101.0, P, "M1-B") == Action.WAIT  # failed before any station was asked: the camera's


def test_report_on_change_and_heartbeat() -> None:
    assert should_report(None, "streaming", None, 0.0, P)
    assert not should_report("streaming", "streaming", 0.0, 29.0, P)
    assert should_report("streaming", "streaming", 0.0, 30.0, P)
    assert should_report("streaming", "reconnecting", 0.0, 1.0, P)


# -- fusion of a station's frames ---------------------------------------------------------------------

def _reading(radius: float, sigma: float = 0.05, flags: tuple[str, ...] = (), core: float | None = 19.0):
    from app.core.vision.measure import BobbinMeasurement

    return BobbinMeasurement(radius_mm=radius, core_radius_mm=core, core_source="measured" if core else None,
                             margin_mm=None if core is None else radius - core, distance_mm=620.0,
                             center_mm=(0.0, 0.0, 620.0), uncertainty_mm=sigma, roi=(0, 0, 10, 10),
                             match_score=0.95, flags=list(flags))


def test_fusion_is_the_median_of_agreeing_frames() -> None:
    from worker.fuse import fuse

    f = fuse([_reading(50.00), _reading(50.04), _reading(49.98), _reading(50.02), _reading(53.0)], 5, 2, 0.5)
    assert f is not None
    # the 53 mm frame is rejected
    assert abs(f.reading.radius_mm - 50.01) < 1e-9 and f.frames_used == 4 and f.frames_total == 5
    assert f.reading.flags == [] and abs(f.spread_mm - 0.06) < 1e-9
    assert f.reading.uncertainty_mm == 0.05  # the single-frame value: frames share calibration and edge bias
    assert f.reading.margin_mm is not None and abs(f.reading.margin_mm - 31.01) < 1e-9


def test_fusion_flags_disagreement_and_majority_flags() -> None:
    from worker.fuse import fuse

    spread = fuse([_reading(50.0, flags=("near_image_border",)), _reading(50.9, flags=("near_image_border",)),
                   _reading(51.8)], 3, 2, 0.5)
    assert spread is not None and {"frames_disagree", "near_image_border"} <= set(spread.reading.flags)
    assert spread.reading.uncertainty_mm > 0.5  # the observed spread, not the optimistic single-frame sigma
    minority = fuse([_reading(50.0, flags=("low_match_score",)), _reading(50.0), _reading(50.01)], 3, 2, 0.5)
    assert minority is not None and minority.reading.flags == []


def test_fusion_needs_enough_frames() -> None:
    from worker.fuse import fuse

    assert fuse([_reading(50.0)], 5, 2, 0.5) is None
    assert fuse([], 5, 1, 0.5) is None
    one = fuse([_reading(50.0, core=None)], 5, 1, 0.5)
    assert one is not None and one.reading.core_radius_mm is None and one.reading.margin_mm is None


# -- frame checks ----------------------------------------------------------------------------------------

def test_frame_problems() -> None:
    import numpy as np

    from worker.frames import frame_problem

    rng = np.random.default_rng(0)
    good = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
    problem, d = frame_problem(good, 64, 48)
    assert problem is None and d is not None
    assert frame_problem(good.copy(), 64, 48, d)[0].startswith("frozen")  # type: ignore[union-attr]
    changed = good.copy()
    changed[0, 0, 0] ^= 1
    assert frame_problem(changed, 64, 48, d)[0] is None  # one pixel of sensor noise is a new frame
    assert frame_problem(None, 64, 48)[0].startswith("empty")  # type: ignore[union-attr]
    assert frame_problem(good, 128, 48)[0].startswith("wrong size: ")  # type: ignore[union-attr]
    assert frame_problem(np.full_like(good, 128), 64, 48)[0].startswith("flat")  # type: ignore[union-attr]
    tail = good.copy()
    tail[-16:] = 128
    assert frame_problem(tail, 64, 48)[0].startswith("truncated")  # type: ignore[union-attr]
