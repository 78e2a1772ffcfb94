"""The straightness probes (``straightness.plane_bend_px``, ``every_plane_bend_px``) on synthetic sides with a known
shape.

A white package's left side, straight in the rectified image, drawn in a raw image of the project's rig with a
grey wall beside it. Straight sides stay well under the shape rule's bend limit (``ShapeRules.max_bend_px``,
0.8 px); a step of 3 px on a third of the rows is far over it.
"""

from __future__ import annotations

import numpy as np
import pytest

from app.core.vision.camera import Eye
from app.core.vision.planes import Planes
from app.core.vision.shape import ShapeRules
from app.core.vision.solver import EdgeLine
from app.core.vision.straightness import (
    STRONGEST_ROWS,
    _strongest_per_row,
    every_plane_bend_px,
    line_in_raw,
    plane_bend_px,
)
from app.simulation.synth import hbvcam_truth

ROWS = np.arange(300, 700, dtype=np.int64)
BOARD_ROWS = slice(420 - 300, 560 - 300)  # where something touches the side, or where it steps
WALL_BGR = (150.0, 150.0, 150.0)
YARN_BGR = (235.0, 235.0, 235.0)
# As grey, as bright as the yarn (0.114 B + 0.587 G + 0.299 R = 239.6), so that grey shows no step between them;
# in blue, darker than the wall and the yarn.
BOARD_BGR = (120.0, 255.0, 255.0)
LIMIT = ShapeRules().max_bend_px


def _eye() -> Eye:
    return hbvcam_truth().rectified().eye("left")


def _line() -> EdgeLine:
    return EdgeLine(slope=0.0, x_ref=960.0, y_ref=500.0, cov=np.zeros((2, 2)), y_span=(300.0, 699.0),
                    n_points=len(ROWS), residual_px=0.1)


def _side(board_px: int = 0, step_px: float = 0.0, hidden: bool = False) -> np.ndarray:
    """(1080, 1920, 3) uint8: wall left of the line, yarn right of it (a one-pixel linear ramp at the raw
    column the rectified line maps to); on ``BOARD_ROWS`` a board ``board_px`` wide touching the side from the
    wall's side, or the side moved ``step_px`` outwards there, or (``hidden``) the yarn there the wall's colour."""
    edge = line_in_raw(_line(), ROWS, _eye())
    edge[BOARD_ROWS] -= step_px
    cols = np.arange(1920, dtype=np.float64)
    image = np.zeros((1080, 1920, 3), np.float64)
    image[:] = WALL_BGR
    for k, row in enumerate(ROWS):
        yarn = np.clip(cols - edge[k] + 0.5, 0.0, 1.0)[:, None]
        wall = np.array(WALL_BGR)
        if board_px and BOARD_ROWS.start <= k < BOARD_ROWS.stop:
            wall = np.where((cols >= edge[k] - board_px)[:, None], BOARD_BGR, WALL_BGR)
        on_board_rows = BOARD_ROWS.start <= k < BOARD_ROWS.stop
        image[row] = (1.0 - yarn) * wall + yarn * np.array(WALL_BGR if hidden and on_board_rows else YARN_BGR)
    rng = np.random.default_rng(3)
    return np.clip(image + rng.normal(0.0, 1.5, image.shape), 0, 255).astype(np.uint8)


def _strict(image: np.ndarray) -> float:
    """The probe on grey (the side's aimed plane here)."""
    planes = Planes(image)
    return plane_bend_px(planes, planes[0], ROWS, "left", _line(), _eye())


def _every_plane(image: np.ndarray) -> float:
    return every_plane_bend_px(Planes(image), ROWS, "left", _line(), _eye())


def test_a_straight_side_bends_by_a_fraction_of_the_limit() -> None:
    # Measured 0.07 px on both (the noise of 1.5 grey levels on a one-pixel ramp).
    image = _side()
    assert _strict(image) < 0.25 * LIMIT and _every_plane(image) < 0.25 * LIMIT


def test_a_board_as_bright_as_the_yarn_in_grey_touching_the_side_does_not_bend_it_on_every_plane() -> None:
    image = _side(board_px=20)
    # Grey takes the board's far edge for the side on its rows (measured 20 px).
    assert _strict(image) > 5 * LIMIT
    # The blue plane shows the silhouette's step on every row (measured 0.07 px, as the side without the board).
    assert _every_plane(image) < 0.25 * LIMIT


@pytest.mark.parametrize("board_px", [0, 20])
@pytest.mark.parametrize("step_px", [1.5, 3.0])
def test_a_step_of_the_package_itself_bends_by_its_size_on_every_plane(board_px: int, step_px: float) -> None:
    # Measured 1.55 and 3.01 px without the board, 1.53 and 2.96 px with it: a bend is the step's size to 0.1 px.
    image = _side(board_px=board_px, step_px=step_px)
    assert _every_plane(image) == pytest.approx(step_px, abs=0.2)
    assert _strict(image) > step_px - 0.2


def test_a_side_made_of_each_row_s_strongest_edge_must_show_on_most_rows() -> None:
    image = _side(hidden=True)  # the side shows on 65 % of the rows
    assert (BOARD_ROWS.stop - BOARD_ROWS.start) / len(ROWS) > 1.0 - STRONGEST_ROWS
    planes = Planes(image)
    guess = line_in_raw(_line(), ROWS, _eye())
    assert _strongest_per_row(planes, ROWS, guess, "left", _line(), _eye()) == float("inf")
    shown = Planes(_side())
    assert _strongest_per_row(shown, ROWS, guess, "left", _line(), _eye()) < 0.25 * LIMIT
