"""The radius solvers against analytic geometry: exact tangents in, exact radius out."""

from __future__ import annotations

import numpy as np
import pytest

from app.core.vision.solver import SOLVERS, EdgeLine, fit_circle, propagate
from app.simulation.synth import rotation_xyz
from tests.geometry_truth import exact_edges, rectified_rig
from tests.tolerances import SOLVER_EXACT_MM, SOLVER_NOISY_Z

CASES = [
    # centre (mm), radius (mm), tilt (deg about x, about z)
    ((0.0, 0.0, 600.0), 60.0, (0.0, 0.0)),
    ((40.0, -30.0, 540.0), 35.0, (0.0, 0.0)),
    ((-120.0, 50.0, 900.0), 115.0, (0.0, 0.0)),
    ((30.0, 10.0, 671.0), 80.0, (3.0, 0.0)),
    ((-50.0, 0.0, 450.0), 45.0, (-2.0, 3.0)),
    ((90.0, -60.0, 750.0), 100.0, (3.0, -3.0)),
]


def _case(centre, radius, tilt):
    P1, P2 = rectified_rig()
    axis = rotation_xyz(tilt[0], 0.0, tilt[1]) @ np.array([0.0, 1.0, 0.0])
    c = np.array(centre)
    return P1, P2, c, axis, exact_edges(P1, c, axis, radius) + exact_edges(P2, c, axis, radius)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize(("centre", "radius", "tilt"), CASES)
def test_exact_tangents_give_exact_radius(solver, centre, radius, tilt) -> None:
    P1, P2, c, axis, edges = _case(centre, radius, tilt)
    fit = fit_circle(P1, P2, edges, ref_y=540.0, solver=solver)
    assert abs(fit.radius_mm - radius) < SOLVER_EXACT_MM
    # The axis: right direction, and the solved point lies on the true axis line.
    assert abs(abs(fit.axis_dir @ axis) - 1.0) < 1e-9
    w = fit.axis_point_mm - c
    assert np.linalg.norm(w - (w @ axis) * axis) < 1e-6
    assert fit.residual_mm < 1e-6
    assert abs(fit.radius_left_mm - fit.radius_right_mm) < 1e-6


def test_tilt_is_not_a_bias() -> None:
    """Assuming vertical edges (the paper's level model) on a 3 degree tilt would be off by millimetres;
    the tangent-plane solver is exact."""
    P1, P2, _, _, edges = _case((20.0, 0.0, 600.0), 60.0, (3.0, 3.0))
    level = [EdgeLine(0.0, e.x_ref, e.y_ref, e.cov, e.y_span, e.n_points, 0.0) for e in edges]
    tilted = fit_circle(P1, P2, edges, 540.0)
    naive = fit_circle(P1, P2, level, 540.0)
    assert abs(tilted.radius_mm - 60.0) < SOLVER_EXACT_MM
    assert abs(naive.radius_mm - 60.0) > 0.05


def test_propagated_sigma_matches_monte_carlo() -> None:
    rng = np.random.default_rng(1)
    P1, P2, _, _, edges = _case((10.0, 0.0, 600.0), 60.0, (1.0, 0.0))
    sigma_x, sigma_s = 0.02, 1e-4
    noisy_edges = [EdgeLine(e.slope, e.x_ref, e.y_ref, np.diag([sigma_s**2, sigma_x**2]), e.y_span,
                            e.n_points, 0.0) for e in edges]
    cov = propagate(lambda es: np.array([fit_circle(P1, P2, es, 540.0).radius_mm]), noisy_edges)
    sigma_r = float(np.sqrt(cov[0, 0]))
    samples = []
    for _ in range(400):
        moved = [EdgeLine(e.slope + rng.normal(0, sigma_s), e.x_ref + rng.normal(0, sigma_x), e.y_ref, e.cov,
                          e.y_span, e.n_points, 0.0) for e in noisy_edges]
        samples.append(fit_circle(P1, P2, moved, 540.0).radius_mm)
    samples_arr = np.array(samples)
    assert 0.8 < samples_arr.std() / sigma_r < 1.2
    assert abs(samples_arr.mean() - 60.0) < SOLVER_NOISY_Z * sigma_r / np.sqrt(len(samples))


def test_batched_propagation_equals_the_generic_one() -> None:
    from app.core.vision.solver import fit_circle_with_covariance

    P1, P2, _, _, edges = _case((30.0, 10.0, 650.0), 70.0, (2.0, -1.0))
    noisy = [EdgeLine(e.slope, e.x_ref, e.y_ref, np.array([[1e-8, 2e-7], [2e-7, 4e-4]]), e.y_span, e.n_points, 0.0)
             for e in edges]
    _, fast = fit_circle_with_covariance(P1, P2, noisy, 540.0)

    def values(es):
        f = fit_circle(P1, P2, es, 540.0)
        return np.array([f.radius_mm, f.radius_left_mm - f.radius_right_mm])

    slow = propagate(values, noisy)
    np.testing.assert_allclose(fast, slow, rtol=1e-3, atol=1e-12)
