"""Localisation pieces: the centroid-distance sequence and its template match (paper Sec. 3.2)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from app.core.vision.errors import InputError
from app.core.vision.localise import (
    Roi,
    centroid_distance_sequence,
    ideal_outline,
    load_template,
    locate_bobbins,
    match_score,
    untapered,
)


def test_sequence_is_invariant_to_start_scale_and_aspect() -> None:
    outline = ideal_outline()
    base = centroid_distance_sequence(outline)
    rolled = np.roll(outline, 17, axis=0)
    stretched = (outline * np.array([3.0, 0.5])).astype(np.int32)
    assert match_score(centroid_distance_sequence(rolled), base) > 0.99
    assert match_score(centroid_distance_sequence(stretched), base) > 0.99


def test_template_prefers_bobbins_to_other_shapes() -> None:
    template = load_template()
    box = cv2.convexHull(ideal_outline(0.0001, 0.0))
    circle = cv2.ellipse2Poly((500, 500), (400, 400), 0, 0, 360, 3).reshape(-1, 1, 2)
    triangle = np.array([[0, 0], [1000, 0], [500, 900]], np.int32).reshape(-1, 1, 2)
    s_box = match_score(centroid_distance_sequence(box), template)
    assert s_box > 0.9
    assert match_score(centroid_distance_sequence(circle), template) < 0.5
    assert match_score(centroid_distance_sequence(triangle), template) < s_box


def _filled(contour: np.ndarray) -> np.ndarray:
    pts = contour.reshape(-1, 2)
    mask = np.zeros((int(pts[:, 1].max()) + 1, int(pts[:, 0].max()) + 1), np.uint8)
    return cv2.fillPoly(mask, [contour.astype(np.int32)], 255)


@pytest.mark.parametrize("narrow_end", [0.5, 0.7, 0.9])
def test_a_cone_outline_untapered_scores_as_the_cylinder(narrow_end: float) -> None:
    """Issue 6: a trapezoid (a cone's outline with its core stubs) scores as the cylinder once its sides'
    taper is taken out; a cylinder needs none, and a triangle is no package."""
    template = load_template()
    cylinder = ideal_outline().reshape(-1, 2).astype(float)
    y = cylinder[:, 1] / 1000.0  # the widest end at the bottom (y = 1000)
    scale = narrow_end + (1.0 - narrow_end) * y
    cone = np.stack([500.0 + (cylinder[:, 0] - 500.0) * scale, cylinder[:, 1]], axis=1)
    cone_hull = cv2.convexHull(cone.astype(np.int32))
    raw = match_score(centroid_distance_sequence(cone_hull), template)
    straight = untapered(cone_hull, _filled(cone_hull))
    assert straight is not None
    fixed = match_score(centroid_distance_sequence(straight), template)
    cyl_hull = cv2.convexHull(cylinder.astype(np.int32))
    target = match_score(centroid_distance_sequence(cyl_hull), template)
    assert fixed > raw and abs(fixed - target) < 0.03, (raw, fixed, target)
    assert untapered(cyl_hull, _filled(cyl_hull)) is None
    triangle = np.array([[0, 0], [1000, 0], [500, 900]], np.int32).reshape(-1, 1, 2)
    assert untapered(triangle, _filled(triangle)) is None


def test_locate_on_render(demo_render) -> None:
    _scene, render = demo_render
    found = locate_bobbins(render.left, load_template(), min_score=0.8)
    assert len(found) >= 2
    roi_found = locate_bobbins(render.left, load_template(), roi=Roi(760, 560, 480, 480), min_score=0.8)
    assert roi_found and all(c.bbox[0] >= 760 and c.bbox[0] + c.bbox[2] <= 1240 for c in roi_found)


@pytest.mark.parametrize("text", ["1,2,3", "a,b,c,d", "0,0,0,10", "1,2,-3,4"])
def test_roi_parse_errors(text: str) -> None:
    with pytest.raises(InputError):
        Roi.parse(text)


@pytest.mark.parametrize("width", [640, 800, 1500, 1920, 3000])
def test_frame_windows_cover_the_frame_and_hold_every_narrow_package(width: int) -> None:
    """The whole-frame windows span the image, stay inside it, and any column span up to half a window wide
    lies wholly inside one of them (``measure.frame_windows``)."""
    from app.core.vision.measure import WINDOW_PX, frame_windows

    windows = frame_windows(width, 1080)
    assert windows[0].x == 0 and windows[-1].x + windows[-1].w == width
    for roi in windows:
        roi.check_inside(width, 1080)
        assert roi.y == 0 and roi.h == 1080 and roi.w == min(WINDOW_PX, width)
    half = min(WINDOW_PX, width) // 2
    for x0 in range(0, width - half + 1, 7):
        assert any(r.x <= x0 and x0 + half <= r.x + r.w for r in windows), x0


def _pair(x0: float, x1: float, y0: int, y1: int, coverage: float = 0.9):  # type: ignore[no-untyped-def]
    """A side pair with clean sides and a closing end face, on rows y0 .. y1 (reduced pixels)."""
    from app.core.vision.side_pairs import Evidence, _Pair
    from app.core.vision.sides import Side

    return _Pair(Side(0.0, x0, y0, y1, 0.9), Side(0.0, x1, y0, y1, 0.9), y0, y1, Evidence(0.9, coverage, 0.8, 0.0))


def test_a_core_stub_stands_beyond_one_package_s_end() -> None:
    """A narrower coaxial pair just above a closed package is its core stub, and no package candidate. It is no
    stub where the wider pair cannot be one package's outline beside it: where it is taller than the wider pair,
    where most of its rows lie among the wider pair's, or where the wider pair's sides run on well past the rows
    they share (foreign c001 and c005 in boxes grown by 15-30 %: on grass and gravel, pairs of a post's and a
    neighbour's sides, or two neighbours', closed by the texture, demoted the package between them as their stub)."""
    from app.core.vision.side_pairs import _with_cores

    def kept(*pairs):  # type: ignore[no-untyped-def]
        return sorted((p.left.x_mid, p.evidence.core) for p in _with_cores(list(pairs)))

    assert kept(_pair(100.0, 700.0, 300, 500), _pair(350.0, 450.0, 240, 305)) == [(100.0, 1.0)]
    package = _pair(250.0, 550.0, 100, 310)
    assert kept(_pair(100.0, 700.0, 300, 420), package) == [(100.0, 0.0), (250.0, 0.0)]  # taller
    assert kept(_pair(100.0, 700.0, 200, 500), package) == [(100.0, 0.0), (250.0, 0.0)]  # mostly inside
    assert kept(_pair(100.0, 700.0, 300, 700, coverage=0.45), package) == [(100.0, 0.0), (250.0, 0.0)]


@pytest.mark.parametrize(("column", "gap", "expected"), [
    ("....#.#.....##....", 2, "....###.....##...."),  # gaps of up to 2 * gap close; a longer one stays open
    ("....#.#....##.....", 2, "....#########....."),
    ("...##......#...", 1, "...##......#..."),
    ("....#........#....", 4, "....##########...."),
])
def test_bridge_closes_gaps_of_up_to_twice_its_gap(column: str, gap: int, expected: str) -> None:
    """The side search's bridging, away from the map's edges (``sides._bridge``: there the erosion's zero border
    clears the rows within ``gap`` of them, a quirk its thresholds were chosen with)."""
    from app.core.vision.sides import _bridge

    hits = np.array([[c == "#"] for c in column])
    assert "".join("#" if v else "." for v in _bridge(hits, gap)[:, 0]) == expected


def test_a_pair_s_reported_evidence_counts_its_sides_on_its_own_rows() -> None:
    """A side that runs on past its package (along the core or the wall) holds steps on the package's rows only; the
    outline handed over is scored on its own rows, where the side search's ``Side.support`` counts the whole run."""
    from app.core.vision.kernels import end_tables
    from app.core.vision.side_pairs import Evidence, SideMaps, _outline_evidence, _Pair, _SideArrays, _supports
    from app.core.vision.sides import TEXTURE_FACTOR, Side

    across = np.zeros((100, 300), np.float32)
    across[25:76, 100] = across[25:76, 201] = 2.0 * TEXTURE_FACTOR  # steps on rows 25-75, a pixel apart in x
    along = np.zeros_like(across)
    maps = SideMaps(0.25, across, along, end_tables(along, TEXTURE_FACTOR))
    left, right = Side(0.0, 100.0, 10, 90, 51 / 81), Side(0.0, 200.0, 10, 90, 51 / 81)
    both = _SideArrays.of([left, right, left])
    support = _supports(across, both, np.array([25, 25, 10]), np.array([75, 75, 90]))
    assert support.tolist() == pytest.approx([1.0, 1.0, 51 / 81])  # the right one within a pixel of its line
    pair = _Pair(left, right, 25, 75, Evidence(51 / 81, 0.9, 0.0, 0.0))
    (evidence,) = _outline_evidence([pair], maps)
    assert evidence.sides == 1.0 and evidence.ends == 0.0 and (evidence.coverage, evidence.core) == (0.9, 0.0)
    assert evidence.score > pair.evidence.score
