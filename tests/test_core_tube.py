"""The core tube's search (app/core/vision/core_tube.py) against analytic geometry."""

from __future__ import annotations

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
