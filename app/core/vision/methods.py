"""The radius methods, chosen by name (``Method``): the paper's geometric method and its baselines.

Every method runs the same pipeline up to the four silhouette lines and the solved axis: that is what
finds the bobbin, tells it from its neighbours and puts the flags on it. A method then decides two things:

- ``solver``: how the four tangent lines give the axis and the radius (``solver.fit_circle``): the angle
  bisectors of each eye's pair meeting at the axis (paper Eq. 5-7, ``bisector``), or the least-squares
  circle tangent to all four (Eq. 6, ``eq6``);
- ``radius``: where the radius comes from, given what the pipeline measured (``Measured``). For the
  geometric methods it is the solver's own radius and propagated sigma; the baselines of the paper's
  Table 1 (``baselines``) replace both with their own, so that a baseline never reports the geometric
  method's uncertainty for errors of centimetres (issue 14).

``measure`` looks a method up in ``METHODS``; adding one is one entry here, not a branch there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from app.core.vision import baselines
from app.core.vision.edges import Silhouette
from app.core.vocabulary import Method


@dataclass(frozen=True)
class Measured:
    """What the pipeline measured of one bobbin, for a method to take its radius from (rectified frame)."""

    radius_mm: float  # the solver's radius (a cone's at mid-height)
    sigma_mm: float  # ... and its propagated one-sigma uncertainty
    package_left: Silhouette  # the package's two sides in the left eye
    core_left: Silhouette | None  # the core tube's two sides in the left eye, where the tube was measured
    core_radius_mm: float | None  # measured, or given where the tube does not show
    focal_px: float
    baseline_mm: float
    reference_distance_mm: float  # the monocular method's fixed scale distance
    working_range_mm: tuple[float, float]
    depth: baselines.SgbmDepth | None  # dense SGBM depth, computed only for a method that needs it


RadiusOf = Callable[[Measured], tuple[float, float]]


@dataclass(frozen=True)
class RadiusMethod:
    """One way of measuring a radius: the tangent solver, and where the reported radius and sigma come from."""

    solver: str  # "bisector" (Eq. 5-7) or "eq6" (Eq. 6)
    radius: RadiusOf
    needs_depth: bool = False  # SGBM: the dense disparity of the whole pair is computed before any bobbin

    @property
    def own_radius(self) -> bool:
        """Whether the reported radius is not the solver's (a baseline's): then nothing about the reading is
        known before the method has measured it."""
        return self.radius is not _solved


def _solved(m: Measured) -> tuple[float, float]:
    return m.radius_mm, m.sigma_mm


def _monocular(m: Measured) -> tuple[float, float]:
    return baselines.monocular_radius_mm(m.package_left, m.focal_px, m.reference_distance_mm, m.working_range_mm)


def _sgbm(m: Measured) -> tuple[float, float]:
    if m.depth is None:  # needs_depth guarantees it; a method registered without it is a programming error
        raise RuntimeError("the SGBM method was run without its depth map")
    return m.depth.radius_mm(m.package_left, m.core_left, m.core_radius_mm, m.focal_px, m.baseline_mm)


METHODS: dict[Method, RadiusMethod] = {
    Method.GEOMETRIC: RadiusMethod("bisector", _solved),
    Method.LSQ: RadiusMethod("eq6", _solved),
    # The baselines locate the bobbin with the geometric solver; only their radius is their own.
    Method.MONOCULAR: RadiusMethod("bisector", _monocular),
    Method.SGBM: RadiusMethod("bisector", _sgbm, needs_depth=True),
}


def method(name: str) -> RadiusMethod:
    """The method called ``name`` (a ``Method`` value); ``ValueError`` for another name (``MeasureOptions``
    refuses unknown names before any measurement)."""
    return METHODS[Method(name)]
