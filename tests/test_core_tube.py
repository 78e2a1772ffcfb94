"""The core tube's search (app/core/vision/core_tube.py) against analytic geometry."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from app.core.vision.core_tube import _longest_runs, tangent_generators


@pytest.mark.parametrize("centre", [(0.0, 0.0, 0.0), (60.0, 0.0, 0.0), (-30.0, 40.0, -10.0)])
def test_generators_are_where_the_tangent_planes_touch(centre: tuple[float, float, float]) -> None:
    """Each generator lies on the cylinder, and the ray from the optical centre to it grazes the surface:
    it is perpendicular to the surface normal there."""
    point, direction, radius = np.array([40.0, 10.0, 600.0]), np.array([0.05, 1.0, 0.02]), 23.5
    a = direction / np.linalg.norm(direction)
    gens = tangent_generators(point, direction, radius, np.array(centre), 80.0, n=9)
    assert gens is not None
    for line in gens:
        for q in line:
            radial = (q - point) - ((q - point) @ a) * a
            assert np.linalg.norm(radial) == pytest.approx(radius, abs=1e-9)
            assert (q - np.array(centre)) @ radial == pytest.approx(0.0, abs=1e-6)
    # The two generators lie either side of the axis as seen from the centre.
    ray = point - np.array(centre)
    side = [np.cross(ray, g[4] - point) @ a for g in gens]
    assert side[0] * side[1] < 0


def test_no_generators_from_inside_the_cylinder() -> None:
    assert tangent_generators(np.zeros(3), np.array([0.0, 1.0, 0.0]), 30.0, np.array([5.0, 3.0, 0.0]), 10.0) is None


@pytest.mark.parametrize(("hits", "expected"), [
    ("..####..", (2, 4)),
    ("##.##....######", (9, 6)),  # a gap of 4 rows ends a run (GAP_ROWS = 3)
    ("#...#...#", (0, 9)),  # gaps of 3 are bridged
    ("......", (0, 0)),
])
def test_longest_run_bridges_short_gaps(hits: str, expected: tuple[int, int]) -> None:
    starts, lengths = _longest_runs(np.array([[c == "#" for c in hits]]))
    assert (int(starts[0]), int(lengths[0])) == expected


def _bobbin_planes(calib: Any, tube_gap_mm: float, box_rows: tuple[float, float], hidden_mm: float = 0.0
                   ) -> tuple[tuple[Any, Any], tuple[Any, Any]]:
    """Both eyes' grey planes of a flat scene drawn from the geometry itself: a dark package (radius 40 mm, 120 mm
    tall, axis vertical at 600 mm) on a light wall, and a 20 mm "tube" 40 mm long on the same axis, starting
    ``tube_gap_mm`` above the package's top. Each region is filled between its predicted silhouette lines. Returns
    the planes and each eye's package box: its rows from ``box_rows[0]`` to ``box_rows[1]`` of the package's height
    (a window's box may start above the package, a side pair's span only its middle rows). Over the ``hidden_mm``
    of the tube nearest the package, its left half is drawn in the wall's grey: that edge does not show there."""
    from app.core.vision.core_tube import columns_on_rows

    point, direction = np.array([0.0, 0.0, 600.0]), np.array([0.0, 1.0, 0.0])
    planes, boxes = [], []
    for eye in calib.eyes():
        plane = np.full((1080, 1920), 150.0, np.float32)
        box = None
        for radius, y0, y1, grey in ((40.0, -60.0, 60.0, 60.0), (20.0, -60.0 - tube_gap_mm - 40.0,
                                                                  -60.0 - tube_gap_mm, 100.0)):
            lines = tangent_generators(point, direction, radius, eye.centre_mm, 200.0, n=401)
            assert lines is not None
            ends = eye.project(np.array([[0.0, y0, 600.0 - radius], [0.0, y1, 600.0 - radius]]))
            rows = np.arange(int(np.ceil(ends[0, 1])), int(np.floor(ends[1, 1])) + 1)
            a, b = (columns_on_rows(line, eye, rows) for line in lines)
            hidden_from = eye.project(np.array([[0.0, y1 - hidden_mm, 600.0 - radius]]))[0, 1] if box else np.inf
            for r, c0, c1 in zip(rows, np.minimum(a, b), np.maximum(a, b), strict=True):
                start = c0 if r < hidden_from else 0.5 * (c0 + c1)
                plane[r, round(float(start)):round(float(c1))] = grey
            if box is None:
                top, height = int(rows[0]), len(rows)
                y = top + round(box_rows[0] * height)
                box = (round(float(min(a.min(), b.min()))), y, round(float(abs(b - a).max())),
                       top + round(box_rows[1] * height) - y)
        planes.append((plane,))
        boxes.append(box)
    return (planes[0], planes[1]), (boxes[0], boxes[1])


@pytest.mark.parametrize(("tube_gap_mm", "box_rows", "hidden_mm", "found"), [
    (0.0, (-0.07, 1.0), 0.0, True),
    # A stub 20 mm (50 rows) beyond the package's end is not its tube, even where the package's box reaches
    # beyond the package and the box's allowance would take it (whole frame, foreign c009's neighbour: a 31.8 mm
    # "tube" on brick joints above its package, for a 19.4 mm one).
    (20.0, (-0.07, 1.0), 0.0, False),
    # One of the tube's edges shows only 20 mm (50 rows) beyond the package's end, the other from it: still the
    # tube (foreign c009 in its box grown by 30 %, the right eye: 36 rows).
    (0.0, (-0.07, 1.0), 20.0, True),
    # A box over the package's middle rows only: the search reaches past the package's own end (whole frame,
    # foreign c000: its side pair spanned 277 of the package's 640 rows, and the tube was never reached).
    (0.0, (0.35, 0.65), 0.0, True),
])
def test_the_tube_starts_where_the_package_s_own_lines_end(tube_gap_mm: float, box_rows: tuple[float, float],
                                                          hidden_mm: float, found: bool) -> None:
    from app.core.vision.core_tube import find_core_tube
    from app.simulation.synth import hbvcam_truth

    calib = hbvcam_truth().rectified()
    planes, boxes = _bobbin_planes(calib, tube_gap_mm, box_rows, hidden_mm)
    search = find_core_tube(planes, boxes, calib, np.array([0.0, 0.0, 600.0]), np.array([0.0, 1.0, 0.0]), 40.0)
    if found:
        assert search.silhouettes is not None, search.reason
        assert search.radius_mm == pytest.approx(20.0, abs=0.5)
    else:
        assert search.silhouettes is None, search.reason
