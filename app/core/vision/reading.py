"""What a measurement is asked and what it gives: its options, one bobbin's reading, one frame's result.

The one contract of a reading inside the measurement core; the service's schemas and the worker's hand-off
(``app.contract``) are built from ``BobbinMeasurement.to_dict``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.core.vision import methods
from app.core.vision.errors import InputError
from app.core.vocabulary import Method, Shape

FloatArray = NDArray[np.float64]


METHODS = tuple(methods.METHODS)  # the names a measurement accepts: the registered methods


@dataclass(frozen=True)
class MeasureOptions:
    """Settings of one measurement; the defaults are the paper's recommendations where it makes them."""

    method: str = Method.GEOMETRIC
    core_radius_mm: float | None = None  # used where the core tube does not show
    working_range_mm: tuple[float, float] = (540.0, 671.0)  # paper Sec. 4.3.1
    border_px: int = 20  # paper Sec. 4.3.2: contours closer than this to the border lose accuracy
    min_match_score: float = 0.8
    search_range_mm: tuple[float, float] = (250.0, 1500.0)  # distances at which anything counts as a bobbin
    plausible_radius_mm: tuple[float, float] = (8.0, 200.0)
    reference_distance_mm: float = 600.0  # the monocular method's fixed scale distance
    template: FloatArray | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; expected one of {', '.join(METHODS)}")
        if self.core_radius_mm is not None and self.core_radius_mm <= 0:
            raise InputError(f"core radius must be positive; got {self.core_radius_mm} mm")
        lo, hi = self.working_range_mm
        if not 0 < lo < hi:
            raise InputError(f"working range must be 0 < min < max; got {lo}-{hi} mm")


@dataclass(frozen=True)
class BobbinMeasurement:
    radius_mm: float
    core_radius_mm: float | None
    core_source: str | None  # a CoreSource, or None
    margin_mm: float | None
    distance_mm: float
    center_mm: tuple[float, float, float]  # a point on the axis at the package's mid-height, left camera frame
    uncertainty_mm: float  # one sigma of radius_mm
    roi: tuple[int, int, int, int]
    match_score: float
    flags: list[str] = field(default_factory=list)
    # Shape (issue 6): cylinder, cone or unknown, and the fit residual that decided it. For a cone,
    # radius_mm is the radius at the visible package's mid-height and center_mm the axis point there.
    shape: str = Shape.CYLINDER
    shape_residual: float = 0.0
    shape_reason: str = ""
    half_angle_deg: float | None = None  # cones: > 0 when the package widens downwards in the image
    radius_profile_mm: dict[str, float] | None = None  # top, middle, bottom, large_end (visible package)
    package_height_mm: float | None = None  # visible package length along the axis
    yarn_volume_cm3: float | None = None  # between package surface and core, over package_height_mm

    def to_dict(self) -> dict[str, Any]:
        return {
            "radius_mm": round(self.radius_mm, 4),
            "core_radius_mm": None if self.core_radius_mm is None else round(self.core_radius_mm, 4),
            "core_source": self.core_source,
            "margin_mm": None if self.margin_mm is None else round(self.margin_mm, 4),
            "distance_mm": round(self.distance_mm, 2),
            "center_mm": [round(v, 3) for v in self.center_mm],
            "uncertainty_mm": round(self.uncertainty_mm, 4),
            "roi": list(self.roi),
            "match_score": round(self.match_score, 4),
            "flags": list(self.flags),
            "shape": self.shape,
            "shape_residual": round(self.shape_residual, 6),
            "shape_reason": self.shape_reason,
            "half_angle_deg": None if self.half_angle_deg is None else round(self.half_angle_deg, 4),
            "radius_profile_mm": None if self.radius_profile_mm is None
            else {k: round(v, 4) for k, v in self.radius_profile_mm.items()},
            "package_height_mm": None if self.package_height_mm is None else round(self.package_height_mm, 2),
            "yarn_volume_cm3": None if self.yarn_volume_cm3 is None else round(self.yarn_volume_cm3, 2),
        }


@dataclass(frozen=True)
class MeasureResult:
    bobbins: list[BobbinMeasurement]
    method: str
    elapsed_ms: float
    # Whole frame, a baseline method: bobbins found (their geometric reading stands) that the method could
    # not measure, as (raw left box X, Y, W, H; why). Never silently dropped (issue 14).
    unmeasured: list[tuple[tuple[int, int, int, int], str]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"bobbins": [b.to_dict() for b in self.bobbins], "method": self.method,
                "elapsed_ms": round(self.elapsed_ms, 2),
                "unmeasured": [{"roi": list(box), "reason": reason} for box, reason in self.unmeasured]}


def plausible(m: BobbinMeasurement, options: MeasureOptions) -> bool:
    lo, hi = options.search_range_mm
    r_lo, r_hi = options.plausible_radius_mm
    return lo <= m.distance_mm <= hi and r_lo <= m.radius_mm <= r_hi
