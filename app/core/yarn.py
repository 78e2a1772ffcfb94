"""Pure rules about yarn: how much is left, and what state a spindle is in. No web or database imports.

Remaining yarn from a measured package radius R on a core of radius r, package height h (millimetres),
package density rho (g/cm^3) and linear density t (tex = grams per 1000 m):

    mass_g   = rho * pi * (R^2 - r^2) * h / 1000          (mm^3 -> cm^3)
    length_m = mass_g / t * 1000
    margin_pct = 100 * (R^2 - r^2) / (R_full^2 - r^2)     (yarn left, by mass, of a full package)

Assumptions: a cylindrical package wound to a uniform density over its whole height, with square ends;
the core's own volume is not yarn. A cone (issue 6) needs the frustum volume instead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime

from app.core.vocabulary import Flag, Shape, Status

__all__ = ["Status"]  # the spindle status is the vocabulary's; app.core.yarn says when each applies


@dataclass(frozen=True)
class BobbinSpec:
    core_radius_mm: float
    full_radius_mm: float
    package_height_mm: float
    tex: float
    density_g_cm3: float
    low_pct: float
    critical_pct: float
    empty_margin_mm: float = 1.0


def radius_left_mm(core_radius_mm: float, s_start_mm2: float, drawn_mm2: float) -> float:
    """The project's one depletion law (every simulator uses it: the forecasting histories, the demo's
    simulated shop): a loom draws yarn at a linear speed, so ``s = R^2 - r_core^2`` (the package's cross-section
    over pi) falls by what it drew, and the radius is what is left over the core (never below the core)."""
    return math.sqrt(core_radius_mm**2 + max(s_start_mm2 - drawn_mm2, 0.0))


def frustum_volume_mm3(r_top_mm: float, r_bottom_mm: float, height_mm: float) -> float:
    """Volume of a cone frustum (a cylinder when the radii are equal): pi h (R1^2 + R1 R2 + R2^2) / 3."""
    return math.pi * height_mm * (r_top_mm**2 + r_top_mm * r_bottom_mm + r_bottom_mm**2) / 3.0


def yarn_volume_mm3(r_top_mm: float, r_bottom_mm: float, height_mm: float, core_radius_mm: float) -> float:
    """The project's one model of the yarn left (issue 15): between the package surface (a frustum; a
    cylinder is its special case) and the core tube over the package height. The measurement core's stored
    volume and the MES view's mass both come from it."""
    return max(frustum_volume_mm3(r_top_mm, r_bottom_mm, height_mm) - math.pi * core_radius_mm**2 * height_mm, 0.0)


def remaining_mass_g(radius_mm: float, core_radius_mm: float, spec: BobbinSpec,
                     half_angle_deg: float | None = None) -> float:
    """Yarn left in grams: ``yarn_volume_mm3`` over the bobbin type's package height, with ``radius_mm`` the
    package's mid-height radius and, for a cone, its measured half-angle (a cone holds pi h (dR)^2 / 12 more
    than the cylinder of its mid-height radius)."""
    half_rise = 0.0 if not half_angle_deg else spec.package_height_mm / 2 * math.tan(math.radians(half_angle_deg))
    r_top, r_bottom = max(radius_mm - half_rise, 0.0), max(radius_mm + half_rise, 0.0)
    return spec.density_g_cm3 * yarn_volume_mm3(r_top, r_bottom, spec.package_height_mm, core_radius_mm) / 1000.0


def remaining_length_m(mass_g: float, spec: BobbinSpec) -> float:
    return mass_g / spec.tex * 1000.0


def margin_pct(radius_mm: float, core_radius_mm: float, spec: BobbinSpec) -> float:
    full = spec.full_radius_mm**2 - core_radius_mm**2
    if full <= 0:
        return 0.0
    return max(0.0, min(100.0, 100.0 * (radius_mm**2 - core_radius_mm**2) / full))


def status_of(margin_mm: float | None, pct: float | None, age_s: float | None, spec: BobbinSpec,
              stale_after_s: float) -> Status:
    """The state the MES sees. Never measured: unknown; too old: stale; else by what is left."""
    if age_s is None:
        return Status.UNKNOWN
    if age_s > stale_after_s:
        return Status.STALE
    if margin_mm is None or pct is None:
        return Status.UNKNOWN
    if margin_mm <= spec.empty_margin_mm:
        return Status.EMPTY
    if pct <= spec.critical_pct:
        return Status.CRITICAL
    if pct <= spec.low_pct:
        return Status.LOW
    return Status.OK


def shape_flags(measured_shape: str | None, expected_shape: str) -> list[Flag]:
    """``shape_mismatch`` when the camera sees a sound cylinder where the layout's bobbin type declares a
    cone, or the other way round: the layout or the creel is wrong, and someone should look. An
    ``unknown`` shape carries ``shape_inconsistent`` from the measurement core already."""
    if measured_shape in (Shape.CYLINDER, Shape.CONE) and measured_shape != expected_shape:
        return [Flag.SHAPE_MISMATCH]
    return []


def ahead_of_clock(stamps: Sequence[datetime], now: datetime, max_ahead_s: float) -> list[int]:
    """Indices of the (timezone-aware) time stamps more than ``max_ahead_s`` after ``now``.

    A reading from the future would stay the spindle's newest for as long as the sender's clock is wrong,
    hiding every correct reading behind it (an older reading changes history, not the state), so such
    readings are refused rather than stored.
    """
    return [i for i, t in enumerate(stamps) if (t - now).total_seconds() > max_ahead_s]
