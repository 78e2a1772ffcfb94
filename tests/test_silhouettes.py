"""Which of the sides' alternatives ``silhouettes.consistent_sides`` takes, against analytic tangent lines.

A cylinder of known radius in the rectified frame of the HBVCAM rig; each eye's located sides and their
alternatives are exact silhouette lines moved by known amounts (a texture stripe inside, a line outside).
Which side bends is given, not probed: the rule under test is the choice, not the probe.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from app.core.vision.edges import CONTRAST_BIAS_PX_LEVELS, SCATTER_BIAS_SHARE, SideFit, Silhouette, located_bias_px
from app.core.vision.silhouettes import consistent_sides, located_bias_mm, solve_tangents
from app.core.vision.solver import EdgeLine
from app.core.vision.straightness import Picks, SideBends
from app.simulation.synth import hbvcam_truth
from tests.geometry_truth import exact_edges

CALIB = hbvcam_truth().rectified()
CENTRE_MM = np.array([30.0, 0.0, 650.0])  # in the rectified left frame
RADIUS_MM = 77.5
LINE_SIGMA_PX = 0.1  # each line's offset sigma: what a located side of ~300 rows gives


class GivenBends(SideBends):
    """The bends of the sides named ``bent`` (eye, side, alternative) are over the limit; all others none."""

    def __init__(self, bent: set[tuple[int, int, int]]) -> None:
        self._bent, self._limit, self._cache = bent, 0.8, {}

    def bend(self, eye: int, side: int, alt: int) -> float:
        return 5.0 if (eye, side, alt) in self._bent else 0.0


def _exact(eye: str) -> list[EdgeLine]:
    P = CALIB.rect.P1 if eye == "left" else CALIB.rect.P2
    lines = exact_edges(P, CENTRE_MM, np.array([0.0, 1.0, 0.0]), RADIUS_MM)
    return [replace(e, cov=np.diag([1e-8, LINE_SIGMA_PX**2])) for e in lines]


def _silhouette(eye: str, moves_px: tuple[tuple[float, ...], tuple[float, ...]]) -> Silhouette:
    """Each side as the exact line moved by each of ``moves_px`` (the first is the located one, px, + right)."""
    plane = np.zeros((4, 4), np.float32)
    y = np.arange(300.0, 700.0)
    sides = []
    for exact, moves in zip(_exact(eye), moves_px, strict=True):
        sides.append([SideFit(replace(exact, x_ref=exact.x_ref + m), np.full(len(y), exact.x_ref + m), y, plane)
                      for m in moves])
    return Silhouette.of(sides[0], sides[1])


def _chosen(left_moves_px: tuple[tuple[float, ...], tuple[float, ...]]) -> tuple[Picks, float]:
    """The picks and radius ``consistent_sides`` takes where the left eye's sides and their alternatives are
    moved by ``left_moves_px``, the right eye's sides are exact, and the left eye's located left side bends."""
    left = _silhouette("left", left_moves_px)
    right = _silhouette("right", ((0.0,), (0.0,)))
    chosen = consistent_sides(CALIB, left, right, "bisector", GivenBends({(0, 0, 0)}))
    assert chosen is not None
    return chosen[4], chosen[3].fit.radius_mm


def test_a_bent_side_is_replaced_by_the_alternative_that_makes_the_eyes_agree() -> None:
    """The left eye's left side bends (something behind it) and sits on a stripe 5 px inside; its alternative
    is the silhouette."""
    picks, radius = _chosen(((5.0, 0.0), (0.0,)))
    assert picks == ((1, 0), (0, 0))
    assert radius == pytest.approx(RADIUS_MM, abs=0.01)


def test_both_sides_of_one_eye_are_not_moved_the_same_way() -> None:
    """The located sides are right, but the left eye's left side bends. Its alternative is a stripe 4 px
    inside, and the right side's is a line 4.5 px outside: together they move the left eye's outline 4 px
    to the right, which both eyes' radii agree with (the depth changes, not the width), 2 mm small. No such
    pair is taken: the located sides come back, for the bend to be flagged."""
    picks, radius = _chosen(((0.0, 4.0), (0.0, 4.5)))
    assert picks == ((0, 0), (0, 0))
    assert radius == pytest.approx(RADIUS_MM, abs=0.01)


def _biased(eye: str, bias_px: tuple[float, float], moves_px: tuple[float, float] = (0.0, 0.0)) -> Silhouette:
    """An eye's exact sides, each moved by ``moves_px`` and declaring ``bias_px`` of systematic offset."""
    plane = np.zeros((4, 4), np.float32)
    y = np.arange(300.0, 700.0)
    sides = [SideFit(replace(e, x_ref=e.x_ref + m, bias_px=b), np.full(len(y), e.x_ref + m), y, plane)
             for e, b, m in zip(_exact(eye), bias_px, moves_px, strict=True)]
    return Silhouette.of([sides[0]], [sides[1]])


def test_the_sides_declared_bias_reaches_the_radius_as_moving_them_by_it_does() -> None:
    """``located_bias_mm`` against the radius the solver gives with each side moved by its declared bias in
    turn (outwards: the radius grows): the quadrature sum of those four changes."""
    bias = {"left": (0.3, 0.1), "right": (0.2, 0.5)}
    left, right = _biased("left", bias["left"]), _biased("right", bias["right"])
    sigma = located_bias_mm(CALIB, left, right, "bisector")
    base = solve_tangents(CALIB, left, right, "bisector").fit.radius_mm
    changes = []
    for eye in ("left", "right"):
        for k, outward in ((0, -1.0), (1, 1.0)):
            moves = [0.0, 0.0]
            moves[k] = outward * bias[eye][k]
            moved = _biased(eye, bias[eye], (moves[0], moves[1]))
            pair = (moved, right) if eye == "left" else (left, moved)
            changes.append(solve_tangents(CALIB, *pair, "bisector").fit.radius_mm - base)
    assert base == pytest.approx(RADIUS_MM, abs=1e-6)
    assert sigma == pytest.approx(float(np.sqrt(np.sum(np.square(changes)))), rel=0.02)
    assert sigma > 0.1  # a few tenths of a pixel at 650 mm: tenths of a millimetre, mostly through the depth


def test_sides_without_declared_bias_add_nothing() -> None:
    assert located_bias_mm(CALIB, _biased("left", (0.0, 0.0)), _biased("right", (0.0, 0.0)), "bisector") == 0.0


@pytest.mark.parametrize(("residual_px", "step_levels"), [(0.0, 3.5), (0.0, 100.0), (1.0, 1e12), (0.6, 20.0)])
def test_a_located_sides_bias_grows_with_its_scatter_and_a_weak_step(residual_px: float, step_levels: float) -> None:
    expected = np.hypot(SCATTER_BIAS_SHARE * residual_px, CONTRAST_BIAS_PX_LEVELS / step_levels)
    assert located_bias_px(residual_px, step_levels) == pytest.approx(expected, rel=1e-9)


def test_a_weak_step_with_scattered_rows_is_worth_tenths_of_a_pixel_and_no_step_is_bounded() -> None:
    """The scale, as chosen on the off-axis renders: a clear step on clean rows carries a few hundredths of a
    pixel; a 15-level step whose rows scatter by 0.6 px, over a third; no step at all is bounded."""
    assert located_bias_px(0.1, 120.0) < 0.06
    assert 0.3 < located_bias_px(0.6, 15.0) < 0.5
    assert located_bias_px(0.0, 0.0) == pytest.approx(CONTRAST_BIAS_PX_LEVELS)


@pytest.mark.parametrize(("eye", "side"), [(0, 0), (0, 1), (1, 0), (1, 1)])
def test_the_fourth_tangent_is_where_the_other_three_put_it(eye: int, side: int) -> None:
    """``silhouettes._fourth_tangent`` against the analytic silhouettes: any three exact sides give the fourth
    to within a thousandth of a pixel (the axis along the image columns, where the row-by-row model is exact)."""
    from app.core.vision.silhouettes import _fourth_tangent

    sils = (_silhouette("left", ((0.0,), (0.0,))), _silhouette("right", ((0.0,), (0.0,))))
    predicted = _fourth_tangent(CALIB, sils, eye, side)
    assert predicted is not None
    xs, ys = predicted
    exact = _exact(("left", "right")[eye])[side]
    np.testing.assert_allclose(xs, exact.x_ref + exact.slope * (ys - exact.y_ref), atol=1e-3)


def test_three_sides_on_a_neighbour_do_not_fix_a_circle_that_far_away() -> None:
    """The prediction is the circle's, not a guess: with the right eye's left side moved 25 px out (on a
    neighbour), the left eye's left side is predicted far from where it is, and the right eye's left side
    from the three true ones exactly where it is."""
    from app.core.vision.silhouettes import _fourth_tangent

    sils = (_silhouette("left", ((0.0,), (0.0,))), _silhouette("right", ((-25.0,), (0.0,))))
    wrong = _fourth_tangent(CALIB, sils, 0, 0)
    right_left = _fourth_tangent(CALIB, sils, 1, 0)
    assert wrong is not None and right_left is not None
    exact_left, exact_right = _exact("left")[0], _exact("right")[0]
    assert abs(float(np.mean(wrong[0])) - exact_left.x_ref) > 10.0
    exact_x = exact_right.x_ref + exact_right.slope * (right_left[1] - exact_right.y_ref)
    np.testing.assert_allclose(right_left[0], exact_x, atol=1e-3)


def test_a_side_on_a_neighbour_in_one_eye_is_completed_from_the_other_three() -> None:
    """The right eye's left side located 25 px out (on a neighbour touching the package in that eye's view), none
    of its alternatives inside: ``consistent_sides`` asks that silhouette for the side where the other three put
    it (``Silhouette.near``, here the exact line) and takes it; the radius is the true one and the side is marked
    completed (the debug picture says so)."""
    plane = np.zeros((4, 4), np.float32)
    y = np.arange(300.0, 700.0)
    exact = _exact("right")[0]
    asked: list[tuple[int, float]] = []

    def near(side: int, xs: np.ndarray, ys: np.ndarray) -> SideFit | None:
        asked.append((side, float(np.mean(xs - (exact.x_ref + exact.slope * (ys - exact.y_ref))))))
        if side != 0:
            return None
        return SideFit(replace(exact, completed=True), np.full(len(y), exact.x_ref), y, plane)

    left = _silhouette("left", ((0.0,), (0.0,)))
    right = replace(_silhouette("right", ((-25.0,), (0.0,))), near=near)
    chosen = consistent_sides(CALIB, left, right, "bisector", GivenBends(set()))
    assert chosen is not None
    disagreement, _, right_chosen, solved, picks = chosen
    assert picks == ((0, 0), (1, 0)) and right_chosen.left.completed
    assert solved.fit.radius_mm == pytest.approx(RADIUS_MM, abs=0.01) and disagreement < 1.0
    assert abs(dict(asked)[0]) < 1e-3  # the prediction it was asked about is the exact line
