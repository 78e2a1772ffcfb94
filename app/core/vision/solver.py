"""From four silhouette lines to the package axis and radius (paper Sec. 3.1; shared/reference/geometry.md).

Each eye sees the package between two silhouette edges. An edge, fitted as an image line ``l`` in the
rectified image of an eye with 3x4 projection ``P``, back-projects to the plane ``pi = P^T l`` through that
eye's centre, tangent to the package. The four planes are parallel to the axis direction ``a``; in the
cross-section plane perpendicular to ``a`` they become four lines tangent to the circle of radius R. That
is the paper's 2-D problem (its Fig. 5, Eq. 1-4), stated without assuming the camera is level:

1. ``a`` = the unit vector most nearly perpendicular to all four plane normals (smallest right singular
   vector of the stacked normals). A pitch or roll between camera and bobbin tilts ``a`` away from the
   image columns; nothing below assumes it is vertical.
2. Each plane is cut with the cross-section through a reference point near the package's mid-height,
   giving a 2-D line ``m . x + d = 0`` with ``|m| = 1``, oriented so that the package lies on its
   positive side (the package lies inside both eyes' wedges).
3. Solvers for the circle (centre c, radius r) tangent to the four lines:

   - ``bisector`` (the paper's geometric method, Sec. 3.1): the internal angle bisector of each eye's
     pair is ``L1(x) - L2(x) = 0``; the two bisectors meet at the centre; r is the distance to the
     tangents (mean of the two eyes).
   - ``eq6`` (the paper's iterative variant): minimise ``sum_i (L_i(c)^2 - r^2)^2`` (Eq. 6, squared so
     that it has a minimum) by Gauss-Newton from a rough start.
   - ``tangent_lsq``: the linear least-squares solution of ``L_i(c) = r`` (geometry.md Sec. 4); with exact
     lines all three agree.

Shapes: lines are ``(4, 3)`` arrays of ``(m_x, m_y, d)`` ordered (left eye: two edges, right eye: two
edges); points are ``(2,)`` or ``(3,)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from app.core.vision.errors import NoBobbinError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class EdgeLine:
    """A silhouette edge in a rectified image: ``x = slope * (y - y_ref) + x_ref`` in pixels.

    Parametrised about ``y_ref`` (the mean row of its points) so that slope and offset are uncorrelated.
    ``cov``: (2, 2) covariance of (slope, x_ref) from the fit residuals. ``bias_px``: the one-sigma offset
    the line may carry beyond ``cov`` from what lies beside the edge (texture, shading, a weak step), which
    averaging over rows does not remove; it enters the reported uncertainty, not the decisions
    (``edges.located_bias_px``, ``silhouettes.located_bias_mm``).
    """

    slope: float
    x_ref: float
    y_ref: float
    cov: FloatArray
    y_span: tuple[float, float]  # first and last row of the points that made it
    n_points: int
    residual_px: float  # RMS residual of the fit
    bias_px: float = 0.0
    step_width_px: int = 0  # where its eye's silhouette is smeared: the steps' width (``edges.wide_offsets``), px
    completed: bool = False  # located where the other three sides put it (``silhouettes._completed``)

    def homogeneous(self, slope: float | None = None, x_ref: float | None = None) -> FloatArray:
        """(3,) image line l with l . (x, y, 1) = 0."""
        s = self.slope if slope is None else slope
        x0 = self.x_ref if x_ref is None else x_ref
        return np.array([1.0, -s, s * self.y_ref - x0])

    def x_at(self, y: float) -> float:
        return self.slope * (y - self.y_ref) + self.x_ref


@dataclass(frozen=True)
class CircleFit:
    """The package cross-section found from four tangent planes, all in the rectified left frame."""

    radius_mm: float
    axis_point_mm: FloatArray  # (3,) a point on the axis at the reference cross-section
    axis_dir: FloatArray  # (3,) unit axis direction, pointing down the image (+y)
    radius_left_mm: float  # the radius seen by each eye's pair of tangents about the solved centre
    radius_right_mm: float
    residual_mm: float  # RMS of L_i(c) - r over the four lines
    # Smallest singular value of the four unit plane normals: ~0 when they share one axis direction (a
    # cylinder); about sin(half-angle) for a cone, whose silhouette planes do not.
    axis_residual: float = 0.0


def camera_centre(P: FloatArray) -> FloatArray:
    """(3,) centre of a finite 3x4 camera P = [M | p4]: C = -M^-1 p4."""
    return np.asarray(-np.linalg.solve(P[:, :3], P[:, 3]), np.float64)


def tangent_planes(Ps: list[FloatArray], lines: FloatArray) -> FloatArray:
    """(4, 4) planes pi_i = P_i^T l_i through each camera centre, scaled to unit normals."""
    planes = np.stack([P.T @ line for P, line in zip(Ps, lines, strict=True)])
    return planes / np.linalg.norm(planes[:, :3], axis=1, keepdims=True)


def estimate_axis(planes: FloatArray) -> FloatArray:
    """(3,) unit axis direction from (4, 4) tangent planes: the direction most nearly perpendicular to all
    four normals (smallest right singular vector). Its sign is chosen to point along +y (down the image)."""
    _, _, vt = np.linalg.svd(planes[:, :3])
    a = vt[-1]
    return a if a[1] >= 0 else -a


def axis_residual(planes: FloatArray) -> float:
    """Smallest singular value of the (4, 3) unit normals: how far the planes are from sharing an axis."""
    return float(np.linalg.svd(planes[:, :3], compute_uv=False)[-1])


def cross_section_basis(a: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Orthonormal (e1, e2) spanning the plane perpendicular to a; e1 is close to the camera x axis."""
    e1 = np.array([1.0, 0.0, 0.0]) - a[0] * a
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    return e1, e2


def cross_section_lines(planes: FloatArray, a: FloatArray, ref_point: FloatArray, interior: FloatArray
                        ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Cut the planes with the cross-section through ``ref_point``; return (lines (4, 3), e1, e2).

    ``interior``: (4, 3) one 3-D point inside the wedge of each plane's eye, used to orient the lines so
    that the package lies on their positive side.
    """
    e1, e2 = cross_section_basis(a)
    s0 = float(a @ ref_point)
    n, d = planes[:, :3], planes[:, 3]
    sign = np.where(np.einsum("ij,ij->i", n, interior) + d < 0, -1.0, 1.0)
    n, d = n * sign[:, None], d * sign
    m = np.column_stack([n @ e1, n @ e2])
    norm = np.linalg.norm(m, axis=1)
    if np.any(norm < 0.5):
        raise NoBobbinError("a silhouette plane is nearly perpendicular to the estimated axis")
    lines = np.column_stack([m, d + s0 * (n @ a)]) / norm[:, None]
    return lines, e1, e2


def _line_values(lines: FloatArray, c: FloatArray) -> FloatArray:
    return lines[:, :2] @ c + lines[:, 2]


def solve_bisector(lines: FloatArray) -> tuple[FloatArray, float]:
    """The paper's geometric method: intersect the two eyes' internal angle bisectors.

    For oriented unit lines the internal bisector of a pair is the locus L_1(x) = L_2(x); two such
    linear equations (one per eye) give the centre directly, no iteration and no start point.
    """
    A = np.array([lines[0, :2] - lines[1, :2], lines[2, :2] - lines[3, :2]])
    rhs = -np.array([lines[0, 2] - lines[1, 2], lines[2, 2] - lines[3, 2]])
    if abs(np.linalg.det(A)) < 1e-9:
        raise NoBobbinError("the two eyes' bisectors are parallel: no depth from this stereo pair")
    c = np.linalg.solve(A, rhs)
    return c, float(np.mean(_line_values(lines, c)))


def solve_tangent_lsq(lines: FloatArray) -> tuple[FloatArray, float]:
    """Linear least squares of L_i(c) = r over the four lines (geometry.md Sec. 4)."""
    A = np.column_stack([lines[:, :2], -np.ones(4)])
    sol, *_ = np.linalg.lstsq(A, -lines[:, 2], rcond=None)
    return np.asarray(sol[:2], np.float64), float(sol[2])


def solve_eq6(lines: FloatArray, start: FloatArray, iterations: int = 50) -> tuple[FloatArray, float]:
    """The paper's iterative method: minimise E = sum_i (L_i(c)^2 - r^2)^2 (Eq. 5-6) by Gauss-Newton.

    ``start``: (2,) initial centre. The paper notes its sensitivity to the start; ours comes from the
    crossing of the two eyes' central rays, which needs no solver of its own.
    """
    c = np.asarray(start, float).copy()
    r = float(np.mean(_line_values(lines, c)))
    for _ in range(iterations):
        v = _line_values(lines, c)
        f = v**2 - r**2
        J = np.column_stack([2 * v[:, None] * lines[:, :2], -2 * r * np.ones(4)])
        step, *_ = np.linalg.lstsq(J, -f, rcond=None)
        c += step[:2]
        r += step[2]
        if np.linalg.norm(step) < 1e-10:
            break
    if not np.isfinite(r) or r <= 0:
        raise NoBobbinError("the iterative solver (Eq. 6) did not converge to a positive radius")
    return c, abs(r)


SOLVERS = ("bisector", "eq6", "tangent_lsq")


@dataclass(frozen=True)
class _Setup:
    """What a fit needs besides the four lines; fixed while the lines are perturbed for propagation."""

    Ps: list[FloatArray]
    rough: FloatArray  # (3,) crossing of the two eyes' central rays: a rough axis point
    interior: FloatArray  # (4, 3) a point inside each plane's wedge


def _setup(P_left: FloatArray, P_right: FloatArray, edges: list[EdgeLine], ref_y: float) -> _Setup:
    centres = [camera_centre(P_left), camera_centre(P_right)]
    # Each eye's central ray through the middle of its two edges: it runs inside both of that eye's
    # wedges, orients the lines, and the crossing of the two rays is a rough centre.
    rays = []
    for k, P in enumerate((P_left, P_right)):
        u = 0.5 * (edges[2 * k].x_at(ref_y) + edges[2 * k + 1].x_at(ref_y))
        d = np.linalg.solve(P[:, :3], np.array([u, ref_y, 1.0]))
        rays.append(d / np.linalg.norm(d) * np.sign(d[2]))
    rough = _closest_point(centres[0], rays[0], centres[1], rays[1])
    depth = float(np.linalg.norm(rough - centres[0]))
    interior = np.array([centres[k // 2] + rays[k // 2] * depth * 0.5 for k in range(4)])
    return _Setup([P_left, P_left, P_right, P_right], rough, interior)


def edge_planes(P_left: FloatArray, P_right: FloatArray, edges: list[EdgeLine]) -> FloatArray:
    """(4, 4) tangent planes of the four edges (left-left, left-right, right-left, right-right)."""
    return tangent_planes([P_left, P_left, P_right, P_right], np.array([e.homogeneous() for e in edges]))


def wedge_interior(P_left: FloatArray, P_right: FloatArray, edges: list[EdgeLine], ref_y: float) -> FloatArray:
    """(4, 3) a point inside each edge's eye wedge (between the eye's two edges), to orient the planes."""
    return _setup(P_left, P_right, edges, ref_y).interior


def _fit(setup: _Setup, edges: list[EdgeLine], solver: str, axis: FloatArray | None) -> CircleFit:
    planes = tangent_planes(setup.Ps, np.array([e.homogeneous() for e in edges]))
    a = estimate_axis(planes) if axis is None else axis / np.linalg.norm(axis)
    lines, e1, e2 = cross_section_lines(planes, a, setup.rough, setup.interior)
    if solver == "bisector":
        c, r = solve_bisector(lines)
    elif solver == "eq6":
        c, r = solve_eq6(lines, np.array([setup.rough @ e1, setup.rough @ e2]))
    else:
        c, r = solve_tangent_lsq(lines)
    vals = _line_values(lines, c)
    point = c[0] * e1 + c[1] * e2 + float(a @ setup.rough) * a
    return CircleFit(
        radius_mm=float(r), axis_point_mm=point, axis_dir=a,
        radius_left_mm=float(np.mean(vals[:2])), radius_right_mm=float(np.mean(vals[2:])),
        residual_mm=float(np.sqrt(np.mean((vals - r) ** 2))), axis_residual=axis_residual(planes),
    )


def fit_circle(P_left: FloatArray, P_right: FloatArray, edges: list[EdgeLine], ref_y: float,
               solver: str = "bisector", axis: FloatArray | None = None) -> CircleFit:
    """Solve the package cross-section from four rectified edge lines (left-left, left-right,
    right-left, right-right) at the reference image row ``ref_y`` of the left eye.

    ``axis``: a known axis direction (the core tube shares the package's), else estimated from the planes.
    """
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}; expected one of {SOLVERS}")
    return _fit(_setup(P_left, P_right, edges, ref_y), edges, solver, axis)


def _bisector_batch(setup: _Setup, slopes: FloatArray, x_refs: FloatArray, y_refs: FloatArray,
                    axis: FloatArray | None) -> FloatArray:
    """(B, 2) of (radius, left-minus-right radius) for B variants of the four lines at once.

    The same steps as ``_fit`` with the bisector solver, vectorised over the batch: the covariance
    propagation needs nine fits per solve, and one batched pass costs about what one fit does.
    ``slopes``, ``x_refs``: (B, 4); ``y_refs``: (4,).
    """
    b = slopes.shape[0]
    lines = np.stack([np.ones_like(slopes), -slopes, slopes * y_refs[None, :] - x_refs], axis=2)  # (B, 4, 3)
    Ps = np.stack(setup.Ps)  # (4, 3, 4)
    planes = np.einsum("ijk,bij->bik", Ps, lines)
    planes /= np.linalg.norm(planes[:, :, :3], axis=2, keepdims=True)
    if axis is None:
        _, _, vt = np.linalg.svd(planes[:, :, :3])
        a = vt[:, -1, :]
        a *= np.where(a[:, 1:2] >= 0, 1.0, -1.0)
    else:
        a = np.broadcast_to(axis / np.linalg.norm(axis), (b, 3))
    e1 = np.array([1.0, 0.0, 0.0])[None, :] - a[:, :1] * a
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(a, e1)
    n, d = planes[:, :, :3], planes[:, :, 3]
    sign = np.where(np.einsum("bij,ij->bi", n, setup.interior) + d < 0, -1.0, 1.0)
    n, d = n * sign[:, :, None], d * sign
    m = np.stack([np.einsum("bij,bj->bi", n, e1), np.einsum("bij,bj->bi", n, e2)], axis=2)  # (B, 4, 2)
    norm = np.linalg.norm(m, axis=2)
    s0 = a @ setup.rough  # (B,)
    dd = (d + s0[:, None] * np.einsum("bij,bj->bi", n, a)) / norm
    m = m / norm[:, :, None]
    A = np.stack([m[:, 0] - m[:, 1], m[:, 2] - m[:, 3]], axis=1)  # (B, 2, 2)
    rhs = -np.stack([dd[:, 0] - dd[:, 1], dd[:, 2] - dd[:, 3]], axis=1)
    c = np.linalg.solve(A, rhs[:, :, None])[:, :, 0]
    vals = np.einsum("bij,bj->bi", m, c) + dd  # (B, 4)
    return np.stack([vals.mean(axis=1), vals[:, :2].mean(axis=1) - vals[:, 2:].mean(axis=1)], axis=1)


def fit_circle_with_covariance(P_left: FloatArray, P_right: FloatArray, edges: list[EdgeLine], ref_y: float,
                               solver: str = "bisector", axis: FloatArray | None = None
                               ) -> tuple[CircleFit, FloatArray]:
    """``fit_circle`` plus the (2, 2) covariance of (radius, left-minus-right radius), propagated from the
    edge lines' covariances (see ``propagate``)."""
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}; expected one of {SOLVERS}")
    setup = _setup(P_left, P_right, edges, ref_y)
    fit = _fit(setup, edges, solver, axis)
    if solver == "bisector":
        return fit, _propagate_batch(setup, edges, axis)

    def values(es: list[EdgeLine]) -> FloatArray:
        f = _fit(setup, es, solver, axis)
        return np.array([f.radius_mm, f.radius_left_mm - f.radius_right_mm])

    return fit, propagate(values, edges)


def _propagate_batch(setup: _Setup, edges: list[EdgeLine], axis: FloatArray | None) -> FloatArray:
    """``propagate`` for the bisector solver, with all perturbed fits in one batched pass."""
    slopes0 = np.array([e.slope for e in edges])
    x0 = np.array([e.x_ref for e in edges])
    y_refs = np.array([e.y_ref for e in edges])
    steps, sigmas = [], []
    for i, e in enumerate(edges):
        w, V = np.linalg.eigh(e.cov)
        for k in range(2):
            sigma = float(np.sqrt(max(w[k], 0.0)))
            if sigma > 0:
                steps.append((i, 1e-3 * sigma * V[:, k]))
                sigmas.append(sigma)
    slopes = np.tile(slopes0, (len(steps) + 1, 1))
    x_refs = np.tile(x0, (len(steps) + 1, 1))
    for row, (i, (ds, dx)) in enumerate(steps, start=1):
        slopes[row, i] += ds
        x_refs[row, i] += dx
    out = _bisector_batch(setup, slopes, x_refs, y_refs, axis)
    cov = np.zeros((2, 2))
    for row, sigma in enumerate(sigmas, start=1):
        deriv = (out[row] - out[0]) / (1e-3 * sigma)
        cov += np.outer(deriv, deriv) * sigma**2
    return cov


def _closest_point(c1: FloatArray, d1: FloatArray, c2: FloatArray, d2: FloatArray) -> FloatArray:
    """Midpoint of the shortest segment between two 3-D lines."""
    w = c1 - c2
    a, b, c = d1 @ d1, d1 @ d2, d2 @ d2
    d, e = d1 @ w, d2 @ w
    den = a * c - b * b
    if abs(den) < 1e-12:
        raise NoBobbinError("the two eyes' rays are parallel: the bobbin is too far for stereo")
    s = (b * e - c * d) / den
    t = (a * e - b * d) / den
    return 0.5 * ((c1 + s * d1) + (c2 + t * d2))


def propagate(fn: Callable[[list[EdgeLine]], FloatArray], edges: list[EdgeLine]) -> FloatArray:
    """Covariance of ``fn(edges)`` (a vector) from the edge lines' (slope, x_ref) covariances.

    Numerical first-order propagation along each line's covariance eigenvectors. The solvers are smooth
    in the line parameters and the errors are a small fraction of a pixel, so forward differences at
    1e-3 of each sigma are exact enough (relative error ~1e-3) and far simpler to keep correct than an
    analytic Jacobian through the SVD and the orientation step.
    """
    base = np.asarray(fn(edges), float)
    cov = np.zeros((base.size, base.size))
    for i, e in enumerate(edges):
        w, V = np.linalg.eigh(e.cov)
        for k in range(2):
            sigma = np.sqrt(max(w[k], 0.0))
            if sigma == 0:
                continue
            h = 1e-3 * sigma
            ds, dx = h * V[:, k]
            moved = list(edges)
            moved[i] = replace(e, slope=e.slope + ds, x_ref=e.x_ref + dx)
            deriv = (np.asarray(fn(moved), float) - base) / h  # per unit along the eigenvector
            cov += np.outer(deriv, deriv) * sigma**2
    return cov
