"""A spindle's package radius against time, drawn as SVG on the server (pure: data in, markup out).

The readings with their uncertainty bars (±2 sigma), flagged readings as hollow diamonds, bobbin changes as
vertical lines, and the forecast from now to run-out with its interval. The forecast follows the
project's depletion law (``app.core.yarn.radius_left_mm``): the loom draws yarn at a steady linear speed, so
``s = R^2 - r_core^2`` falls linearly in time and the radius falls along a square root, steepest at the end.

Drawn on the server, not by a chart script: the page stays a few kilobytes, works without a network, and
the picture is the same for every browser (and for a test that reads the markup).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime, timedelta
from html import escape

from app.core.yarn import radius_left_mm

WIDTH, HEIGHT = 960, 380
MARGIN_LEFT, MARGIN_RIGHT, MARGIN_TOP, MARGIN_BOTTOM = 64, 24, 28, 44
FORECAST_STEPS = 48
# Colour-blind safe (Okabe-Ito): readings blue, flagged orange, forecast vermilion, changes purple.
BLUE, ORANGE, VERMILION, PURPLE, GREY = "#0072B2", "#E69F00", "#D55E00", "#CC79A7", "#888888"
TimeScale = Callable[[datetime], float]  # a time to its x in the picture
RadiusScale = Callable[[float], float]  # a radius in mm to its y


@dataclass(frozen=True)
class ChartReading:
    measured_at: datetime
    radius_mm: float
    uncertainty_mm: float
    flags: tuple[str, ...] = ()
    picture_url: str | None = None


@dataclass(frozen=True)
class ChartChange:
    changed_at: datetime
    source: str  # "detected" or "operator"


@dataclass(frozen=True)
class ChartForecast:
    """The run-out line: from (``from_at``, ``s_mm2`` = R^2 - r_core^2) to the core at ``empty_at``
    (``app.core.forecast.Forecast.line_from``), and the interval of the run-out time."""

    from_at: datetime
    s_mm2: float
    empty_at: datetime
    earliest: datetime | None = None
    latest: datetime | None = None


def spindle_chart(readings: list[ChartReading], changes: list[ChartChange], core_radius_mm: float,
                  full_radius_mm: float, forecast: ChartForecast | None, start: datetime, end: datetime,
                  title: str) -> str:
    """The SVG document. ``start``/``end`` bound the time axis; readings and changes outside are left out."""
    shown = [r for r in readings if start <= r.measured_at <= end]
    top = max([full_radius_mm] + [r.radius_mm + 2 * r.uncertainty_mm for r in shown])
    bottom = max(core_radius_mm - 5.0, 0.0)
    span_s = max((end - start).total_seconds(), 1.0)
    plot_w, plot_h = WIDTH - MARGIN_LEFT - MARGIN_RIGHT, HEIGHT - MARGIN_TOP - MARGIN_BOTTOM

    def x(t: datetime) -> float:
        return MARGIN_LEFT + plot_w * (t - start).total_seconds() / span_s

    def y(r: float) -> float:
        return MARGIN_TOP + plot_h * (top - r) / (top - bottom)

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {WIDTH} {HEIGHT}" class="chart" role="img" '
           f'data-readings="{len(shown)}" data-flagged="{sum(1 for r in shown if r.flags)}" '
           f'data-changes="{len(changes)}" font-family="sans-serif" font-size="12">',
           f"<title>{escape(title)}</title>",
           f'<rect x="{MARGIN_LEFT}" y="{MARGIN_TOP}" width="{plot_w}" height="{plot_h}" fill="#fff" stroke="#ccc"/>']
    out += _axes(start, end, bottom, top, x, y)
    out.append(f'<line class="core" x1="{MARGIN_LEFT}" x2="{MARGIN_LEFT + plot_w}" y1="{y(core_radius_mm):.1f}" '
               f'y2="{y(core_radius_mm):.1f}" stroke="{GREY}" stroke-dasharray="6 4"/>'
               f'<text x="{MARGIN_LEFT + 4}" y="{y(core_radius_mm) - 4:.1f}" fill="{GREY}">core {core_radius_mm:.1f} mm'
               "</text>")
    for c in changes:
        if start <= c.changed_at <= end:
            out.append(f'<line class="change" x1="{x(c.changed_at):.1f}" x2="{x(c.changed_at):.1f}" '
                       f'y1="{MARGIN_TOP}" y2="{MARGIN_TOP + plot_h}" stroke="{PURPLE}" stroke-width="2" '
                       f'stroke-dasharray="4 3"><title>bobbin change ({escape(c.source)}) {_stamp(c.changed_at)}'
                       "</title></line>")
    if forecast is not None and forecast.empty_at > forecast.from_at:
        out += _forecast(forecast, core_radius_mm, x, y)
    for r in shown:
        out.append(_reading(r, x(r.measured_at), y))
    out.append(_legend())
    out.append("</svg>")
    return "\n".join(out)


def _forecast(f: ChartForecast, core: float, x: TimeScale, y: RadiusScale) -> list[str]:
    s0 = max(f.s_mm2, 0.0)

    def curve(until: datetime) -> list[tuple[float, float]]:
        span = until - f.from_at
        return [(x(f.from_at + span * (i / FORECAST_STEPS)), y(radius_left_mm(core, s0, s0 * i / FORECAST_STEPS)))
                for i in range(FORECAST_STEPS + 1)]

    out = []
    if f.earliest is not None and f.latest is not None and f.earliest > f.from_at:
        band = curve(f.earliest) + list(reversed(curve(f.latest)))
        out.append(f'<polygon class="interval" points="{_points(band)}" fill="{VERMILION}" fill-opacity="0.15">'
                   f"<title>run-out between {_stamp(f.earliest)} and {_stamp(f.latest)} (95 %)</title></polygon>")
    out.append(f'<polyline class="forecast" points="{_points(curve(f.empty_at))}" fill="none" stroke="{VERMILION}" '
               f'stroke-width="2" stroke-dasharray="8 4"><title>forecast: empty at {_stamp(f.empty_at)}</title>'
               "</polyline>")
    return out


def _reading(r: ChartReading, cx: float, y: RadiusScale) -> str:
    lo, hi = y(r.radius_mm - 2 * r.uncertainty_mm), y(r.radius_mm + 2 * r.uncertainty_mm)
    cy = y(r.radius_mm)
    tip = f"{_stamp(r.measured_at)}: {r.radius_mm:.2f} ± {r.uncertainty_mm:.2f} mm"
    if r.flags:
        tip += " — flags: " + ", ".join(r.flags)
    bar = (f'<line x1="{cx:.1f}" x2="{cx:.1f}" y1="{lo:.1f}" y2="{hi:.1f}" stroke="{GREY}"/>'
           f'<line x1="{cx - 3:.1f}" x2="{cx + 3:.1f}" y1="{lo:.1f}" y2="{lo:.1f}" stroke="{GREY}"/>'
           f'<line x1="{cx - 3:.1f}" x2="{cx + 3:.1f}" y1="{hi:.1f}" y2="{hi:.1f}" stroke="{GREY}"/>')
    if r.flags:
        mark = (f'<path class="reading flagged" d="M{cx:.1f} {cy - 5:.1f} l5 5 l-5 5 l-5 -5 z" fill="#fff" '
                f'stroke="{ORANGE}" stroke-width="2"/>')
    else:
        mark = f'<circle class="reading" cx="{cx:.1f}" cy="{cy:.1f}" r="3" fill="{BLUE}"/>'
    group = f"<g>{bar}{mark}<title>{escape(tip)}</title></g>"
    if r.picture_url:
        return f'<a href="{escape(r.picture_url)}" target="_blank">{group}</a>'
    return group


def _axes(start: datetime, end: datetime, bottom: float, top: float, x: TimeScale, y: RadiusScale
          ) -> list[str]:
    out = []
    step_mm = _nice_step((top - bottom) / 6)
    v = math.ceil(bottom / step_mm) * step_mm
    while v <= top:
        out.append(f'<line x1="{MARGIN_LEFT - 4}" x2="{WIDTH - MARGIN_RIGHT}" y1="{y(v):.1f}" y2="{y(v):.1f}" '
                   f'stroke="#eee"/><text x="{MARGIN_LEFT - 8}" y="{y(v) + 4:.1f}" text-anchor="end">{v:g}</text>')
        v += step_mm
    span_s = (end - start).total_seconds()
    step_s = next((m * 60 for m in (5, 10, 15, 30, 60, 120, 180, 360, 720, 1440, 2880, 5760, 10080)
                   if span_s / (m * 60) <= 8), 20160 * 60)
    first = math.ceil(start.timestamp() / step_s) * step_s  # ticks on whole multiples of the step (UTC)
    tick = datetime.fromtimestamp(first, tz=start.tzinfo)
    while tick <= end:
        midnight = tick.hour == tick.minute == 0
        label = tick.strftime("%d %b %H:%M" if midnight or step_s >= 86400 else "%H:%M")
        out.append(f'<line x1="{x(tick):.1f}" x2="{x(tick):.1f}" y1="{MARGIN_TOP}" y2="{HEIGHT - MARGIN_BOTTOM + 4}" '
                   f'stroke="#eee"/><text x="{x(tick):.1f}" y="{HEIGHT - MARGIN_BOTTOM + 18}" '
                   f'text-anchor="middle">{label}</text>')
        tick += timedelta(seconds=step_s)
    out.append(f'<text x="16" y="{MARGIN_TOP + (HEIGHT - MARGIN_TOP - MARGIN_BOTTOM) / 2:.0f}" '
               f'transform="rotate(-90 16 {MARGIN_TOP + (HEIGHT - MARGIN_TOP - MARGIN_BOTTOM) / 2:.0f})" '
               'text-anchor="middle">package radius, mm</text>')
    out.append(f'<text x="{WIDTH - MARGIN_RIGHT}" y="{HEIGHT - 6}" text-anchor="end" fill="{GREY}">time (UTC)</text>')
    return out


def _legend() -> str:
    x0, y0 = MARGIN_LEFT + 8, 16
    return (f'<g class="legend"><circle cx="{x0}" cy="{y0}" r="3" fill="{BLUE}"/>'
            f'<text x="{x0 + 8}" y="{y0 + 4}">reading ±2σ</text>'
            f'<path d="M{x0 + 110} {y0 - 5} l5 5 l-5 5 l-5 -5 z" fill="#fff" stroke="{ORANGE}" stroke-width="2"/>'
            f'<text x="{x0 + 120}" y="{y0 + 4}">flagged</text>'
            f'<line x1="{x0 + 190}" x2="{x0 + 190}" y1="{y0 - 7}" y2="{y0 + 7}" stroke="{PURPLE}" stroke-width="2"/>'
            f'<text x="{x0 + 196}" y="{y0 + 4}">bobbin change</text>'
            f'<line x1="{x0 + 300}" x2="{x0 + 330}" y1="{y0}" y2="{y0}" stroke="{VERMILION}" stroke-width="2" '
            f'stroke-dasharray="8 4"/><text x="{x0 + 336}" y="{y0 + 4}">forecast, 95 % interval shaded</text></g>')


def _nice_step(raw: float) -> float:
    magnitude = 10 ** math.floor(math.log10(max(raw, 1e-9)))
    return next(m * magnitude for m in (1, 2, 5, 10) if m * magnitude >= raw)


def _points(pts: list[tuple[float, float]]) -> str:
    return " ".join(f"{px:.1f},{py:.1f}" for px, py in pts)


def _stamp(t: datetime) -> str:
    return t.strftime("%Y-%m-%d %H:%M UTC")
