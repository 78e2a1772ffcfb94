"""The run-out model against generated histories with known truth."""

from __future__ import annotations

import dataclasses
import math
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from app.core.forecast import TUBE_PRIOR, Filter, Reading, forecast, observe, replaced, tube_mm
from app.core.yarn import BobbinSpec
from app.simulation.histories import Segment, SpindleTruth, readings

SPEC = BobbinSpec(core_radius_mm=19, full_radius_mm=110, package_height_mm=150, tex=20, density_g_cm3=0.45,
                  low_pct=25, critical_pct=10)
FULL = 110**2 - 19**2
T0 = datetime(2026, 1, 1, tzinfo=UTC)


def run(rs: list[Reading]) -> tuple[Filter, list[str]]:
    f, events = Filter(), []
    for r in rs:
        u = observe(f, r, SPEC)
        f = u.filter
        events.append(u.event)
    return f, events


def hours(t: datetime) -> float:
    return (t - T0).total_seconds() / 3600


def test_constant_speed_forecast_within_5_percent_after_30_minutes() -> None:
    truth = SpindleTruth(SPEC, T0, [Segment(0, -FULL / 8)])  # a full package lasts 8 h
    rs = readings(truth, np.arange(0, 0.51, 5 / 60), 0.05, np.random.default_rng(1))
    f, _ = run(rs)
    fc = forecast(f, SPEC, rs[-1].measured_at)
    true_empty = truth.empty_after(0.5)
    assert fc.state == "consuming" and fc.empty_at is not None and true_empty is not None
    remaining = true_empty - 0.5
    assert abs(hours(fc.empty_at) - true_empty) / remaining < 0.05
    lo, hi = fc.empty_interval  # type: ignore[misc]
    assert hours(lo) <= true_empty <= hours(hi)
    assert fc.rate_mm2_per_h == pytest.approx(-FULL / 8, rel=0.05)
    # g/h and m/min follow from the bobbin type
    assert fc.rate_g_per_h == pytest.approx(FULL / 8 * np.pi * 150 * 0.45 / 1000, rel=0.05)
    assert fc.rate_m_per_min == pytest.approx(fc.rate_g_per_h / 20 * 1000 / 60)
    assert fc.low_at is not None and fc.critical_at is not None and fc.low_at < fc.critical_at < fc.empty_at


def test_stop_and_restart() -> None:
    truth = SpindleTruth(SPEC, T0, [Segment(0, -FULL / 8), Segment(1.0, 0.0), Segment(3.0, -FULL / 8)])
    rs = readings(truth, np.arange(0, 4.01, 5 / 60), 0.05, np.random.default_rng(2))
    during = [r for r in rs if hours(r.measured_at) <= 2.9]
    f, events = run(during)
    standing = forecast(f, SPEC, during[-1].measured_at)
    # Stopped, with the run-out if the loom restarts now (issue 12: no forecast while stopped was 9 % of the
    # loaded instants), and the flat readings of the stop are no bobbin change.
    assert standing.state == "stopped" and "bobbin_change" not in events and standing.empty_at is not None
    left_h = truth.s_at(2.9) / (FULL / 8)
    assert hours(standing.empty_at) == pytest.approx(hours(during[-1].measured_at) + left_h, rel=0.05)
    f, events = run(rs)
    fc = forecast(f, SPEC, rs[-1].measured_at)
    assert fc.state == "consuming" and "bobbin_change" not in events
    true_empty = truth.empty_after(4.0)
    assert true_empty is not None and fc.empty_at is not None
    assert abs(hours(fc.empty_at) - true_empty) / (true_empty - 4.0) < 0.10


def test_speed_change_is_followed() -> None:
    truth = SpindleTruth(SPEC, T0, [Segment(0, -FULL / 10), Segment(1.0, -FULL / 5)])
    rs = readings(truth, np.arange(0, 2.51, 5 / 60), 0.05, np.random.default_rng(3))
    f, _ = run(rs)
    assert forecast(f, SPEC, rs[-1].measured_at).rate_mm2_per_h == pytest.approx(-FULL / 5, rel=0.1)


def test_bobbin_change_restarts_the_series() -> None:
    truth = SpindleTruth(SPEC, T0, [Segment(0, -FULL / 4)], changes_h=[3.5])
    rs = readings(truth, np.arange(0, 4.51, 5 / 60), 0.05, np.random.default_rng(4))
    f, events = run(rs)
    assert events.count("bobbin_change") == 1
    changed_at = hours(rs[events.index("bobbin_change")].measured_at)
    assert 3.5 <= changed_at <= 3.5 + 5 / 60 + 1e-9
    fc = forecast(f, SPEC, rs[-1].measured_at)
    assert fc.changes == 1 and fc.margin_mm == pytest.approx(truth.radius_at(4.5) - 19, abs=0.5)
    assert fc.rate_mm2_per_h == pytest.approx(-FULL / 4, rel=0.1)  # the loom's speed carried over


def test_outliers_and_flagged_readings_do_not_move_the_forecast() -> None:
    truth = SpindleTruth(SPEC, T0, [Segment(0, -FULL / 8)])
    times = np.arange(0, 2.01, 5 / 60)
    clean = readings(truth, times, 0.05, np.random.default_rng(5))
    dirty = list(clean)
    dirty[10] = Reading(dirty[10].measured_at, dirty[10].radius_mm - 25, 0.05, 19)
    dirty[15] = Reading(dirty[15].measured_at, dirty[15].radius_mm + 12, 0.05, 19, ("left_right_disagree",))
    fc_clean = forecast(run(clean)[0], SPEC, clean[-1].measured_at)
    f, events = run(dirty)
    fc = forecast(f, SPEC, dirty[-1].measured_at)
    # The flagged upward reading waits for the next one, which does not agree: an outlier, no change.
    assert events[10] == "outlier" and events[15] == "pending" and "bobbin_change" not in events
    assert fc.empty_at is not None and fc_clean.empty_at is not None
    assert abs((fc.empty_at - fc_clean.empty_at).total_seconds()) < 300
    assert fc.outliers == 2


def test_sparse_irregular_patrols() -> None:
    rng = np.random.default_rng(6)
    truth = SpindleTruth(SPEC, T0, [Segment(0, -FULL / 12)])
    times = np.sort(rng.uniform(0, 3.0, 12))
    f, events = run(readings(truth, times, 0.1, rng))
    fc = forecast(f, SPEC, T0)
    true_empty = truth.empty_after(float(times[-1]))
    assert "bobbin_change" not in events and fc.empty_at is not None and true_empty is not None
    assert abs(hours(fc.empty_at) - true_empty) / (true_empty - times[-1]) < 0.05


def test_operator_replacement_and_no_false_changes() -> None:
    truth = SpindleTruth(SPEC, T0, [Segment(0, -FULL / 6)], changes_h=[2.0])
    rs = readings(truth, np.arange(0, 3.0, 5 / 60), 0.1, np.random.default_rng(7))
    f = Filter()
    events = []
    for r in rs:
        if hours(r.measured_at) >= 2.0 and f.changes == 0:
            f = replaced(f, r.measured_at)  # the operator posted the change before the next patrol
        u = observe(f, r, SPEC)
        f, events = u.filter, [*events, u.event]
    assert "bobbin_change" not in events and f.changes == 1
    assert forecast(f, SPEC, rs[-1].measured_at).rate_mm2_per_h == pytest.approx(-FULL / 6, rel=0.15)


def test_never_measured_and_too_little_data() -> None:
    assert forecast(Filter(), SPEC, T0).state == "insufficient_data"
    truth = SpindleTruth(SPEC, T0, [Segment(0, -FULL / 8)])
    f, _ = run(readings(truth, np.array([0.0]), 0.05, np.random.default_rng(8)))
    fc = forecast(f, SPEC, T0)
    assert fc.state == "insufficient_data" and fc.empty_at is None and fc.margin_mm is not None
    # Two readings a quarter of an hour apart already give a rate, and with it a forecast.
    f, _ = run(readings(truth, np.array([0.0, 0.25]), 0.05, np.random.default_rng(8)))
    assert forecast(f, SPEC, T0).empty_at is not None


def test_a_near_zero_rate_caps_the_forecast_instead_of_overflowing() -> None:
    f = Filter(t=T0, s=5000.0, v=-1e-9, p_ss=1.0, p_sv=0.0, p_vv=1e-12, readings=10, series_start=T0, changes=1)
    fc = forecast(f, SPEC, T0)  # a new bobbin with a vanishing rate: still consuming by state, capped in time
    assert fc.empty_at is None or fc.empty_at <= T0.replace(year=T0.year + 2)


def test_predicted_empty_is_when_the_yarn_runs_out() -> None:
    """Issue 12: predicted_empty_at was when the margin reached 1 mm; it is when the radius reaches the core."""
    truth = SpindleTruth(SPEC, T0, [Segment(0, -FULL / 8)])
    rs = readings(truth, np.arange(0, 1.01, 5 / 60), 0.05, np.random.default_rng(9))
    fc = forecast(run(rs)[0], SPEC, rs[-1].measured_at)
    assert fc.empty_at is not None
    assert hours(fc.empty_at) == pytest.approx(8.0, abs=0.25)  # s = 0 after 8 h, not the 1 mm margin's 7.7 h


def test_a_long_stop_then_a_swap_gives_one_change() -> None:
    """Half the false changes on realistic data came while the loom stood: flat readings ended up above a level
    that kept falling. Here a loom stands 3 h, then the bobbin is swapped."""
    truth = SpindleTruth(SPEC, T0, [Segment(0, -FULL / 3), Segment(1.0, 0.0), Segment(4.0, -FULL / 3)],
                         changes_h=[5.0])
    rs = readings(truth, np.arange(0, 6.0, 7 / 60), 0.2, np.random.default_rng(10))
    _, events = run(rs)
    assert events.count("bobbin_change") == 1
    first_after = next(i for i, r in enumerate(rs) if hours(r.measured_at) >= 5.0)
    assert events.index("bobbin_change") in (first_after, first_after + 1)


def test_an_upward_outlier_is_not_a_change_and_a_swap_is_confirmed_by_the_next_reading() -> None:
    truth = SpindleTruth(SPEC, T0, [Segment(0, -FULL / 6)], changes_h=[2.0], start_s=0.6 * FULL)
    rs = readings(truth, np.arange(0, 3.0, 6 / 60), 0.1, np.random.default_rng(11))
    spike = 6
    rs[spike] = Reading(rs[spike].measured_at, rs[spike].radius_mm + 15.0, 0.1, 19)
    f, events = run(rs)
    assert events[spike] == "pending" and events[spike + 1] != "bobbin_change"
    assert events.count("bobbin_change") == 1 and f.changes == 1
    assert f.outliers >= 1


def test_the_mes_stop_holds_the_forecast_still() -> None:
    """PUT /machines/{id}/state: while the loom stands its forecast holds still, and after it runs again the
    time it stood is not counted as drawing yarn."""
    from datetime import timedelta

    from app.core.forecast import machine_state

    truth = SpindleTruth(SPEC, T0, [Segment(0, -FULL / 8)])
    rs = readings(truth, np.arange(0, 1.01, 5 / 60), 0.05, np.random.default_rng(12))
    f, _ = run(rs)
    last = rs[-1].measured_at
    running = forecast(f, SPEC, last)
    assert running.empty_at is not None
    stood = machine_state(f, False, last)
    later = last + timedelta(hours=2)
    held = forecast(stood, SPEC, later)
    assert held.state == "stopped" and held.empty_at is not None
    assert (held.empty_at - running.empty_at).total_seconds() == pytest.approx(7200, abs=60)
    resumed = machine_state(stood, True, later)
    again = forecast(resumed, SPEC, later)
    assert again.state == "consuming" and again.empty_at is not None
    assert (again.empty_at - running.empty_at).total_seconds() == pytest.approx(7200, abs=60)
    # The next reading, two hours of standing later, is not taken for a slow loom.
    nxt = Reading(later + timedelta(minutes=5), truth.radius_at(1.0 + 5 / 60), 0.05, 19)
    u = observe(resumed, nxt, SPEC)
    assert u.event == "accepted" and u.filter.v == pytest.approx(-FULL / 8, rel=0.1)


def test_a_swap_read_late_on_a_fast_loom_is_still_found() -> None:
    """The robot charged for an hour; meanwhile a fast loom emptied its bobbin and drew a new one down to
    near the old level. The first reading rises a little; the next is below the old level, but exactly the
    risen one less what the loom draws: a change, found at the second reading."""
    from datetime import timedelta

    rate = FULL / 1.0  # a package lasts an hour
    rs = [Reading(T0 + timedelta(minutes=6 * k), math.sqrt((0.85 * FULL - rate * k / 10) + 19**2), 0.05, 19)
          for k in range(6)]  # s from 0.85 to 0.35 of a full package
    rs += [Reading(T0 + timedelta(hours=1.5), math.sqrt(0.4 * FULL + 19**2), 0.05, 19),
           Reading(T0 + timedelta(hours=1.6), math.sqrt(0.3 * FULL + 19**2), 0.05, 19)]
    _, events = run(rs)
    assert events[6] == "pending" and events[7] == "bobbin_change"


def _fast_loom_then_gap(after: list[tuple[float, float]]) -> list[str]:
    """A loom that empties a package in an hour, read every 6 min down to 0.35 of a full package, then the
    readings ``after``: (hours, share of a full package)."""
    from datetime import timedelta

    rate = FULL / 1.0
    rs = [Reading(T0 + timedelta(minutes=6 * k), math.sqrt((0.85 * FULL - rate * k / 10) + 19**2), 0.05, 19)
          for k in range(6)]
    rs += [Reading(T0 + timedelta(hours=at), math.sqrt(share * FULL + 19**2), 0.05, 19) for at, share in after]
    return run(rs)[1]


def test_a_swap_read_below_the_old_level_is_found_when_the_old_bobbin_must_have_run_out() -> None:
    """The robot charged for 70 min; the old bobbin (0.35 of a package, 21 min of running left) ran out and the
    new one was drawn down to 0.2 of a package: no rise at all. The old bobbin cannot hold yarn after 70 min of
    running, so the reading is a new bobbin's, confirmed by the next one where the loom's rate puts it."""
    events = _fast_loom_then_gap([(1.7, 0.2), (1.8, 0.1)])
    assert events[6] == "pending" and events[7] == "bobbin_change"


def test_a_new_bobbin_read_once_then_at_its_core_is_a_change_only_when_the_gap_could_draw_it_so_far() -> None:
    """A new bobbin read once, at 0.15 of a package, then empty: a change when the gap before it was long
    enough to draw a full package down to 0.15 (70 min at an hour a package); after a 6-minute gap the same two
    readings are an upward outlier on a spindle whose old bobbin ran out."""
    assert _fast_loom_then_gap([(1.7, 0.15), (1.95, 0.0)])[6:] == ["pending", "bobbin_change"]
    events = _fast_loom_then_gap([(0.9, 0.0), (1.0, 0.15), (1.25, 0.0)])
    assert "bobbin_change" not in events


def _mes_gap_events(mes: bool, after: list[tuple[float, float]]) -> list[str]:
    """A loom that empties a package in two hours, read every 6 min from 0.9 to 0.65 of a full package, then the
    readings ``after`` (hours, share of a full package); with ``mes`` the MES has said the loom runs."""
    from datetime import timedelta

    from app.core.forecast import machine_state

    rate = FULL / 2.0
    rs = [Reading(T0 + timedelta(minutes=6 * k), math.sqrt((0.9 * FULL - rate * k / 10) + 19**2), 0.05, 19)
          for k in range(6)]
    rs += [Reading(T0 + timedelta(hours=at), math.sqrt(share * FULL + 19**2), 0.05, 19) for at, share in after]
    f = machine_state(Filter(), True, T0) if mes else Filter()
    events = []
    for r in rs:
        u = observe(f, r, SPEC)
        f, _ = u.filter, events.append(u.event)
    return events


def test_a_swap_with_no_rise_is_found_when_the_mes_says_the_loom_ran_through_the_gap() -> None:
    """The robot was away 80 min while the MES says the loom ran: the old bobbin (0.65 of a package, at half a
    package an hour) must have lost at least 0.53 of one, yet the next reading shows 0.67: a new bobbin put on 40
    min into the gap, drawn down to the old level. No rise shows it; the MES rules out the stop that would
    explain it. Without the MES the same readings are a loom that stood part of the gap, and no change."""
    after = [(0.5 + 80 / 60, 0.667), (0.6 + 80 / 60, 0.617)]
    assert _mes_gap_events(True, after)[6:] == ["pending", "bobbin_change"]
    assert "bobbin_change" not in _mes_gap_events(False, after)


def test_with_the_mes_a_patrol_s_usual_gap_never_makes_a_change_of_a_level_a_little_high() -> None:
    """Over a patrol's usual minutes the loss the MES's running hours demand is a few sigma of the level: a
    reading a little above the falling level (here 12 min later at the old level, 0.1 of a package less than
    the loom should have drawn) and the next in line are not a change."""
    assert "bobbin_change" not in _mes_gap_events(True, [(0.7, 0.65), (0.8, 0.6)])


def test_a_second_swap_within_one_gap_is_found_with_the_loom_s_last_rate() -> None:
    """A fast loom (a package an hour): a swap read at once, then the robot away 84 min. The new bobbin, one
    reading old, has no rate of its own, but its loom's was known a reading ago: at the slow end of it the new
    bobbin ran out in the gap, so a reading at 0.6 of a package is a third bobbin, confirmed by the next."""
    events = _fast_loom_then_gap([(0.6, 1.0), (2.0, 0.6), (2.1, 0.5)])
    assert events[6:] == ["bobbin_change", "pending", "bobbin_change"]


def test_a_series_reopened_by_a_model_behind_restart_still_knows_its_loom_s_rate() -> None:
    """A fast loom (a package an hour) on its second bobbin; a flagged reading 8 mm high lifts the level, the
    next two far below it restart the series with its rate reopened to 50 %. Then the robot charges for 75 min:
    the bobbin (half a package, 30 min left) runs out and a third is drawn below the old level. The series has
    learned from three intervals, so its own rate, reopened, is not known; the loom's (known, and not disputed
    by the series' own estimate) says the old bobbin ran out. (The forecasting benchmark, seed 5, spindle 22:
    with the series' own rate only, the swap was never found.)"""
    from datetime import timedelta

    rate = FULL / 1.0

    def at(h: float, s: float, flags: tuple[str, ...] = (), above_mm: float = 0.0) -> Reading:
        return Reading(T0 + timedelta(hours=h), math.sqrt(max(s, 0.0) + 19**2) + above_mm, 0.05, 19, flags)

    rs = [at(k / 10, 0.9 * FULL - rate * k / 10) for k in range(6)]  # the first bobbin, 0.9 to 0.4
    rs += [at(h, FULL - rate * (h - 1.0)) for h in (1.0, 1.1, 1.2, 1.3)]  # the second, swapped at 1.0 h
    rs += [at(1.4, FULL - rate * 0.4, ("partial_occlusion",), above_mm=8.0)]
    rs += [at(h, FULL - rate * (h - 1.0)) for h in (1.45, 1.5)]
    rs += [at(h, FULL - rate * (h - 2.3)) for h in (2.75, 2.85)]  # the third, on at 2.3 h
    f, events = run(rs)
    assert events[6] == "bobbin_change" and events[10:13] == ["stood", "outlier", "restart"]
    assert events[13:] == ["pending", "bobbin_change"]
    assert f.changes == 2


def _stand_through_visits(flag_at: int | None) -> list[str]:
    """A loom drawing a package in 9 h, read every 6 min, stands from 2 h on, read every 4 min while it stands
    (each visit's drop is within the noise, so no single interval says it stands)."""
    from datetime import timedelta

    rate = FULL / 9.0
    s_stop = 0.5 * FULL
    rs = [Reading(T0 + timedelta(minutes=6 * k), math.sqrt(s_stop + rate * (2.0 - k / 10) + 19**2), 0.25, 19)
          for k in range(21)]
    rng = np.random.default_rng(21)
    for k in range(1, 16):
        flags = ("low_match_score",) if k == flag_at else ()
        radius = math.sqrt(s_stop + 19**2) + float(rng.normal(0, 0.25)) - (1.0 if k == flag_at else 0.0)
        rs.append(Reading(T0 + timedelta(hours=2, minutes=4 * k), radius, 0.25, 19, flags))
    return run(rs)[1]


def test_a_loom_standing_through_visits_minutes_apart_is_no_change() -> None:
    """The forecasting benchmark's commonest false change: the prediction pulls the filtered level down through
    each few-minute interval of a standing loom, most through a flagged reading (small weight), until a plain
    reading at the same height stands several mm above the level. It does not stand above the reading before
    it: no change."""
    for flag_at in (None, 6, 10):
        assert "bobbin_change" not in _stand_through_visits(flag_at), flag_at


SWAP_RATE = FULL / 5.0  # mm^2/h: a package in 5 h


def _swap_with_a_low_second_reading() -> list[Reading]:
    """A loom at ``SWAP_RATE`` read every 6 min: the old bobbin runs out at 1.5 h and stands empty; a full one goes
    on at 2 h, and its second reading is 16 mm low (indices: 20 readings of the old bobbin, then the new one's)."""
    from datetime import timedelta

    rs = [Reading(T0 + timedelta(minutes=6 * k), math.sqrt(max(0.3 * FULL - SWAP_RATE * k / 10, 0.0) + 19**2), 0.15,
                  19) for k in range(20)]
    new_on = T0 + timedelta(hours=2)
    for k in range(8):
        radius = math.sqrt(FULL - SWAP_RATE * k / 10 + 19**2) - (16.0 if k == 1 else 0.0)
        rs.append(Reading(new_on + timedelta(minutes=6 * k), radius, 0.15, 19))
    return rs


def test_a_downward_outlier_as_a_new_bobbin_s_second_reading_gives_one_change() -> None:
    """The new series has no rate of its own and rejects no outlier yet, so a reading 16 mm low became its
    level; the next plain reading rose above it and was a second change. It is not above the reading before
    the dip, and the dip fell faster than the loom's known rate can draw: one change."""
    events = run(_swap_with_a_low_second_reading())[1]
    assert events.count("bobbin_change") == 1 and events[20] == "bobbin_change"


def test_a_fast_loom_s_new_bobbin_below_a_reading_two_visits_old_is_still_a_change() -> None:
    """A loom that empties a package in an hour: the new bobbin, drawn for a while before it is read, is below
    the old bobbin's reading of two visits ago (0.45) but above its last (0.35), which the loom's rate explains:
    a change, confirmed by the next reading."""
    events = _fast_loom_then_gap([(0.6, 0.44), (0.65, 0.39)])
    assert events[6:] == ["pending", "bobbin_change"]


def test_the_filter_round_trips_through_the_store_s_json() -> None:
    """The service stores the filter as JSON after every reading: every field comes back, and a state stored
    before a field was added (here the recent readings) loads with that field empty."""
    import json

    from app.core.forecast import from_json, to_json

    truth = SpindleTruth(SPEC, T0, [Segment(0, -FULL / 4)], changes_h=[3.5])
    rs = readings(truth, np.arange(0, 4.0, 5 / 60), 0.05, np.random.default_rng(4))
    f, _ = run(rs)
    assert len(f.recent) == 2 and f.changes == 1
    assert from_json(json.loads(json.dumps(to_json(f)))) == f
    old = to_json(f)
    del old["recent"]
    assert from_json(old).recent == ()


def test_a_new_bobbin_s_downward_outlier_is_rejected_by_the_loom_s_known_rate() -> None:
    """The same swap as above: the reading 16 mm low is rejected at once (the loom's last rate, known within
    20 %, cannot draw that much in 6 minutes even at its fast end), so the level and the rate stay the loom's."""
    f, events = run(_swap_with_a_low_second_reading())
    assert events[20] == "bobbin_change" and events[21] == "outlier" and events.count("bobbin_change") == 1
    assert f.v == pytest.approx(-SWAP_RATE, rel=0.1)


def test_a_gross_outlier_after_a_rejected_reading_is_no_model_behind() -> None:
    """A running series (a package in 3 h, known rate) rejects a reading 2.5 mm low; three minutes later one 10 mm
    low: the two are not a loom faster than thought (no loom draws that much in three minutes) but two outliers.
    Before, the level restarted at the second, and the next plain reading was a change."""
    from datetime import timedelta

    rate = FULL / 3.0
    rs = [Reading(T0 + timedelta(minutes=6 * k), math.sqrt(0.9 * FULL - rate * k / 10 + 19**2), 0.1, 19)
          for k in range(12)]

    def at(minutes: float, low_mm: float = 0.0) -> Reading:
        s = 0.9 * FULL - rate * minutes / 60
        return Reading(T0 + timedelta(minutes=minutes), math.sqrt(s + 19**2) - low_mm, 0.1, 19)

    rs += [at(72, 2.5), at(75, 10.0), at(81), at(87)]
    _, events = run(rs)
    assert events[12:14] == ["outlier", "outlier"] and "bobbin_change" not in events


def test_the_spindle_s_tube_is_learned_from_the_measured_cores() -> None:
    """A spindle configured with a 19 mm core holds a 21 mm tube, measured on one reading in seven. The tube is
    learned (the configured core counting as ``TUBE_PRIOR`` readings), the level moves with it so that no reading
    jumps (taking each reading's own core into its level moved it by 19^2 - 21^2 = -80 mm^2 and back: with the
    configured core 2 mm under the tube the benchmark's false changes went from 10 to 96, docs/benchmarks.md), the
    margin is to the learned tube, and the yarn is forecast to run out sooner than at the configured core. A core
    misread by more than ``TUBE_GATE_MM`` is not taken."""
    truth = SpindleTruth(SPEC, T0, [Segment(0, -FULL / 8)])
    plain = [dataclasses.replace(r, core_radius_mm=None)
             for r in readings(truth, np.arange(0, 6.0, 5 / 60), 0.05, np.random.default_rng(3))]
    cored = [dataclasses.replace(r, core_radius_mm=21.0) if k % 7 == 3 else r for k, r in enumerate(plain)]
    (f_plain, events_plain), (f_cored, events_cored) = run(plain), run(cored)
    assert "bobbin_change" not in events_cored and events_cored.count("accepted") == events_plain.count("accepted")
    n = sum(r.core_radius_mm is not None for r in cored)
    assert tube_mm(f_cored, SPEC) == pytest.approx((TUBE_PRIOR * 19 + n * 21) / (TUBE_PRIOR + n))
    now = plain[-1].measured_at
    fc_plain, fc_cored = forecast(f_plain, SPEC, now), forecast(f_cored, SPEC, now)
    radius = math.sqrt(f_cored.s + tube_mm(f_cored, SPEC) ** 2)
    assert radius == pytest.approx(math.sqrt(f_plain.s + 19**2), abs=0.05)  # the same package, read the same
    assert fc_cored.margin_mm == pytest.approx(radius - tube_mm(f_cored, SPEC))
    assert fc_cored.empty_at is not None and fc_plain.empty_at is not None and fc_cored.empty_at < fc_plain.empty_at
    misread = run([*cored, dataclasses.replace(plain[-1], measured_at=now + timedelta(minutes=5), core_radius_mm=30.0)])
    assert misread[0].cores == f_cored.cores
