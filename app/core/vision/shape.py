"""Package shape from the four silhouette planes: cylinder, cone, or neither (issue 6; the paper's Sec. 5
names conical bodies as the next step).

A right circular cone (or cylinder) with unit axis ``a`` and half-angle ``alpha`` is the envelope of the
spheres centred on its axis, of radius ``r(s) cos(alpha)`` at axial position ``s``. A plane with unit
normal ``n`` pointing into the package is therefore tangent to it exactly when, for every ``s``,

    n . (P + s a) + d = r(s) cos(alpha),   r(s) = R + s tan(alpha)

i.e. (Eq. C1) ``n . a = sin(alpha)`` and (Eq. C2) ``n . P + d = R cos(alpha)``, with ``P`` the axis point
of the reference cross-section and ``R`` the radius there. A cylinder is ``alpha = 0``: the normals are
perpendicular to the axis (solver.py step 1) and C2 is the cross-section tangency of the paper's Eq. 1-4.

With four planes (two per eye) both conditions are over-determined: 4 equations C1 for (a, alpha) and 4
equations C2 for (P in the cross-section, R). Both are solved in closed form:

- C1: minimise ``sum_i (n_i . a - s)^2`` over unit ``a`` and ``s = sin(alpha)``. For a given ``a`` the best
  ``s`` is the mean of ``n_i . a``, so ``a`` is the smallest right singular vector of the *centred*
  normals (the cylinder's ``a`` is that of the uncentred ones). The smallest singular value over 2 is the
  RMS residual of C1 (``angle_residual``).
- C2: linear least squares for (u, v, R) with ``P = P0 + u e1 + v e2``.

The eyes' two planes each contain that eye's centre, so for a cone they meet in the line from the eye to
the apex and the two eyes' lines meet at the apex: it is this 60 mm stereo baseline that separates a cone
from a cylinder pitched towards the camera, which one eye alone cannot tell apart. The trade-off chosen:
the closed form is not the joint maximum-likelihood fit of all 8 equations, but on analytic planes with
0.05 px edge noise it gives the half-angle to 0.03 deg and the radius to 0.03 mm (tests/test_shape.py),
far inside what the edges allow, without iterations that could wander for a near-cylinder whose apex is
kilometres away.

Shapes: planes (4, 4) rows (n_x, n_y, n_z, d) in the rectified left frame, any sign; ``interior`` (4, 3)
one point inside each plane's eye wedge (it orients the normals into the package).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.core.vision.solver import EdgeLine, cross_section_basis, edge_planes, propagate, wedge_interior
from app.core.vocabulary import Shape
from app.core.yarn import frustum_volume_mm3, yarn_volume_mm3  # noqa: F401 - the one yarn-left model

FloatArray = NDArray[np.float64]

@dataclass(frozen=True)
class ConeFit:
    """A cone (or cylinder, ``half_angle_deg`` ~ 0) tangent to four planes, in the rectified left frame."""

    axis_dir: FloatArray  # (3,) unit, pointing down the image (+y)
    axis_point_mm: FloatArray  # (3,) axis point of the reference cross-section
    radius_mm: float  # radius at axis_point_mm
    half_angle_deg: float  # > 0: the radius grows along +axis_dir (down the image)
    angle_residual: float  # RMS of n_i . a - sin(alpha) over the four planes (Eq. C1)
    residual_mm: float  # RMS of n_i . P + d_i - R cos(alpha) (Eq. C2)
    radius_left_mm: float  # the radius each eye's pair of planes alone gives at the reference (Eq. C2)
    radius_right_mm: float

    def radius_at(self, s_mm: float | FloatArray) -> float | FloatArray:
        """Radius at axial offset ``s_mm`` from the reference cross-section (along +axis_dir)."""
        return self.radius_mm + np.asarray(s_mm) * math.tan(math.radians(self.half_angle_deg))

    def moved_to(self, s_mm: float) -> ConeFit:
        """The same cone with its reference cross-section ``s_mm`` further along the axis."""
        dr = float(self.radius_at(s_mm)) - self.radius_mm
        return ConeFit(self.axis_dir, self.axis_point_mm + s_mm * self.axis_dir, self.radius_mm + dr,
                       self.half_angle_deg, self.angle_residual, self.residual_mm, self.radius_left_mm + dr,
                       self.radius_right_mm + dr)


def inward(planes: FloatArray, interior: FloatArray) -> FloatArray:
    """(4, 4) planes with unit normals pointing into the package (its interior on the positive side)."""
    planes = planes / np.linalg.norm(planes[:, :3], axis=1, keepdims=True)
    sign = np.where(np.einsum("ij,ij->i", planes[:, :3], interior) + planes[:, 3] < 0, -1.0, 1.0)
    return np.asarray(planes * sign[:, None], np.float64)


def fit_cone(planes: FloatArray, interior: FloatArray, ref_point: FloatArray) -> ConeFit:
    """The cone tangent to four planes (Eq. C1, C2), its reference cross-section through ``ref_point``."""
    pl = inward(planes, interior)
    n, d = pl[:, :3], pl[:, 3]
    centred = n - n.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred)
    a = vt[-1] if vt[-1][1] >= 0 else -vt[-1]
    s = float(np.mean(n @ a))
    c = math.sqrt(max(1.0 - s * s, 0.0))
    e1, e2 = cross_section_basis(a)
    A = np.column_stack([n @ e1, n @ e2, -c * np.ones(len(n))])
    b = -(n @ ref_point + d)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    point = ref_point + sol[0] * e1 + sol[1] * e2
    resid = A @ sol - b
    per_plane = (n @ point + d) / c  # each plane's own radius at the reference (Eq. C2 solved for R)
    return ConeFit(axis_dir=a, axis_point_mm=point, radius_mm=float(sol[2]),
                   half_angle_deg=math.degrees(math.asin(max(-1.0, min(1.0, s)))),
                   angle_residual=float(sv[-1] / math.sqrt(len(n))),
                   residual_mm=float(np.sqrt(np.mean(resid**2))),
                   radius_left_mm=float(per_plane[:2].mean()), radius_right_mm=float(per_plane[2:].mean()))


def fit_cone_with_covariance(P_left: FloatArray, P_right: FloatArray, edges: list[EdgeLine], ref_y: float,
                             ref_point: FloatArray) -> tuple[ConeFit, FloatArray]:
    """``fit_cone`` of the four rectified edges plus the (2, 2) covariance of (half-angle deg, radius mm at
    ``ref_point``'s cross-section), propagated from the edge lines' covariances (``solver.propagate``)."""
    interior = wedge_interior(P_left, P_right, edges, ref_y)
    cone = fit_cone(edge_planes(P_left, P_right, edges), interior, ref_point)

    def values(es: list[EdgeLine]) -> FloatArray:
        moved = fit_cone(edge_planes(P_left, P_right, es), interior, ref_point)
        # The radius where the unperturbed fit has its reference, so that a tilt of the axis does not
        # count as a change of radius.
        s = float((cone.axis_point_mm - moved.axis_point_mm) @ moved.axis_dir)
        return np.array([moved.half_angle_deg, float(moved.radius_at(s))])

    return cone, propagate(values, edges)




@dataclass(frozen=True)
class ShapeRules:
    """Thresholds of the shape decision, set on rendered and analytic scenes (docs/measurement.md)."""

    cone_min_half_angle_deg: float = 0.3  # below this, a taper changes a radius by < 0.4 mm over 150 mm
    cone_sigmas: float = 4.0  # ... and it must be this many sigmas from zero
    max_angle_residual: float = 2.5e-3  # Eq. C1 RMS; renders of sound packages stay below ~1e-3
    max_residual_mm: float = 0.5  # Eq. C2 RMS
    max_profile_px: float = 24.0  # the coarse outline (8 px steps) off straight lines: a big step, a hand
    max_bend_px: float = 0.8  # the full-resolution silhouette off its line (a small step, a bulge)


@dataclass(frozen=True)
class ShapeVerdict:
    shape: str  # cylinder | cone | unknown
    residual: float  # the number that decided it (see ``reason``)
    reason: str


def classify(cone: ConeFit, sigma_half_angle_deg: float, profile_px: float, bend_px: float = 0.0,
             rules: ShapeRules = ShapeRules(), bent_side: str = "a silhouette") -> ShapeVerdict:
    """Cylinder, cone or unknown, from the cone fit, its half-angle uncertainty and the straightness of
    the silhouettes: ``profile_px``, the worst RMS distance of the coarse outline's sides from straight
    lines over the whole visible package, and ``bend_px``, the worst disagreement of a side's upper and
    lower halves at full resolution (``edges.bend_px``), of the side ``bent_side`` names."""
    if bend_px > rules.max_bend_px:
        return ShapeVerdict(Shape.UNKNOWN, bend_px,
                            f"{bent_side} bends by {bend_px:.1f} px (step, bulge or something in front)")
    if profile_px > rules.max_profile_px:
        return ShapeVerdict(Shape.UNKNOWN, profile_px,
                            f"outline not straight: {profile_px:.1f} px off a line (step, bulge or occlusion)")
    if cone.angle_residual > rules.max_angle_residual:
        return ShapeVerdict(Shape.UNKNOWN, cone.angle_residual,
                            f"the four tangent planes fit no cone or cylinder (residual {cone.angle_residual:.4f})")
    if cone.residual_mm > rules.max_residual_mm:
        return ShapeVerdict(Shape.UNKNOWN, cone.residual_mm,
                            f"the four tangent planes fit no cone or cylinder ({cone.residual_mm:.2f} mm off)")
    angle = abs(cone.half_angle_deg)
    if angle >= rules.cone_min_half_angle_deg and angle >= rules.cone_sigmas * sigma_half_angle_deg:
        return ShapeVerdict(Shape.CONE, angle, f"half-angle {angle:.2f} deg (+- {sigma_half_angle_deg:.2f})")
    return ShapeVerdict(Shape.CYLINDER, angle, f"half-angle {angle:.2f} deg is within noise of 0")
