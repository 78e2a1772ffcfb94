"""The spindle chart (app/ui/chart.py) against analytic truth: where each mark must be on the picture."""

from __future__ import annotations

import math
import re
from datetime import UTC, datetime, timedelta

import pytest

from app.ui import chart
from app.ui.chart import ChartChange, ChartForecast, ChartReading, spindle_chart

T0 = datetime(2026, 12, 18, 6, tzinfo=UTC)
CORE, FULL = 19.0, 110.0


def _draw(readings: list[ChartReading], forecast: ChartForecast | None = None, title: str = "t") -> str:
    return spindle_chart(readings, [ChartChange(T0 + timedelta(hours=2), "detected")], CORE, FULL, forecast, T0,
                         T0 + timedelta(hours=10), title)


def _scale() -> tuple:
    """The chart's own mapping, as its docstring defines it: time linear in x, radius linear in y."""
    top, bottom = FULL, CORE - 5.0
    plot_w = chart.WIDTH - chart.MARGIN_LEFT - chart.MARGIN_RIGHT
    plot_h = chart.HEIGHT - chart.MARGIN_TOP - chart.MARGIN_BOTTOM

    def x(t: datetime) -> float:
        return chart.MARGIN_LEFT + plot_w * (t - T0).total_seconds() / (10 * 3600)

    def y(r: float) -> float:
        return chart.MARGIN_TOP + plot_h * (top - r) / (top - bottom)

    return x, y


def test_readings_sit_at_their_time_and_radius_with_their_bars() -> None:
    x, y = _scale()
    at = T0 + timedelta(hours=4)
    svg = _draw([ChartReading(at, 60.0, 0.5)])
    cx, cy = (float(v) for v in re.search(r'<circle class="reading" cx="([\d.]+)" cy="([\d.]+)"', svg).groups())
    assert cx == pytest.approx(x(at), abs=0.06) and cy == pytest.approx(y(60.0), abs=0.06)
    bar = re.search(r'<line x1="[\d.]+" x2="[\d.]+" y1="([\d.]+)" y2="([\d.]+)" stroke="#888888"/>', svg)
    assert float(bar.group(1)) == pytest.approx(y(59.0), abs=0.06)  # ±2 sigma
    assert float(bar.group(2)) == pytest.approx(y(61.0), abs=0.06)


def test_the_forecast_follows_the_depletion_law_to_the_core() -> None:
    """s = R^2 - r^2 falls linearly: halfway in time, R = sqrt(r^2 + s0/2); at run-out, the core."""
    x, y = _scale()
    start, empty = T0 + timedelta(hours=3), T0 + timedelta(hours=9)
    s0 = 70.0**2 - CORE**2
    svg = _draw([], ChartForecast(start, s0, empty, T0 + timedelta(hours=8), T0 + timedelta(hours=10)))
    pts = [tuple(map(float, p.split(","))) for p in
           re.search(r'class="forecast" points="([^"]+)"', svg).group(1).split()]
    assert len(pts) == chart.FORECAST_STEPS + 1
    assert pts[0] == pytest.approx((x(start), y(70.0)), abs=0.06)
    half = pts[chart.FORECAST_STEPS // 2]
    assert half == pytest.approx((x(start + (empty - start) / 2), y(math.sqrt(CORE**2 + s0 / 2))), abs=0.06)
    assert pts[-1] == pytest.approx((x(empty), y(CORE)), abs=0.06)
    assert 'class="interval"' in svg


def test_flags_changes_and_text_are_marked_and_escaped() -> None:
    svg = _draw([ChartReading(T0 + timedelta(hours=1), 80.0, 0.1, ("low_match_score",), "/measurements/7/picture"),
                 ChartReading(T0 + timedelta(hours=1.5), 79.0, 0.1)], title="<script>alert(1)</script>")
    assert 'data-readings="2"' in svg and 'data-flagged="1"' in svg
    assert svg.count('class="reading flagged"') == 1 and svg.count('class="change"') == 1
    assert '<a href="/measurements/7/picture"' in svg
    assert "<script>" not in svg and "&lt;script&gt;" in svg
    outside = _draw([ChartReading(T0 - timedelta(hours=1), 80.0, 0.1)])
    assert 'data-readings="0"' in outside, "only the window's readings are drawn"
