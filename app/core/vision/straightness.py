"""How straight a package's sides are: the probes that the choice of sides and the shape rule read.

A sound cylinder's or cone's side stays within about a tenth of a pixel of its fitted line over all its
rows; a step where layers sloughed, two packages merged, or a texture line taken for the silhouette does
not. The probes search every row of the package again near each fitted line (``edges.find_edge_points``)
and measure the bend of what they find (``edges.bend_px``); ``profile_px`` does the same, coarsely, on the
localiser's outline.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from app.core.vision.camera import Eye, StereoCalibration
from app.core.vision.edges import Silhouette, bend_px, find_edge_points, wide_offsets
from app.core.vision.kernels import median
from app.core.vision.localise import Region
from app.core.vision.shape import ShapeRules
from app.core.vision.solver import EdgeLine

FloatArray = NDArray[np.float64]
Planes = Sequence[NDArray[np.float32]]  # one eye's image planes, grey first (``planes.Planes``)
Picks = tuple[tuple[int, int], tuple[int, int]]  # per eye, the left and the right side's alternative


STRAIGHTNESS_SEARCH_PX = 30  # how far from the fitted line a side's rows are searched for their own edge
STRONGEST_ROWS = 0.75  # the share of rows a side made of each row's strongest edge must cover


def line_in_raw(line: EdgeLine, rows: NDArray[np.int64], eye: Eye) -> FloatArray:
    """Raw-image column of a line of ``eye``'s rectified image on each raw row: points along the line are taken back
    through the rectifying rotation and the lens distortion, then interpolated by row."""
    y_rect = np.arange(float(rows.min()) - 80.0, float(rows.max()) + 80.0, 2.0)
    ux, uy = eye.unrectify(line.slope * (y_rect - line.y_ref) + line.x_ref, y_rect)
    order = np.argsort(uy)
    return np.interp(rows.astype(float), uy[order], ux[order])


def probe_rows(package: Region) -> NDArray[np.int64] | None:
    """The middle 80 % of a package's rows, or None where it is too short to probe."""
    rows, _, _ = package.row_extent()
    n = len(rows)
    return None if n < 40 else rows[int(0.1 * n):int(0.9 * n)]


def plane_bend_px(gray: Planes, plane: NDArray[np.float32], rows: NDArray[np.int64], side: str, line: EdgeLine,
                  eye: Eye) -> float:
    """One side's bend on grey and on the plane it was aimed on where that is another (``edges``: where the
    wall differs from the yarn in hue, grey shows the yarn's texture more clearly than the silhouette, and
    a colour plane's 4:2:0 chroma can bend by a pixel where the wall's colour changes). A real step or
    bulge shows on every plane that shows the side: the straighter counts."""
    guess = line_in_raw(line, rows, eye)
    planes = [gray[0]] + ([plane] if plane is not gray[0] else [])
    return min(side_bend_px(p, rows, guess, side, line, eye) for p in planes)


def every_plane_bend_px(gray: Planes, rows: NDArray[np.int64], side: str, line: EdgeLine, eye: Eye) -> float:
    """One side's bend with each row's strongest edge over every plane (``_strongest_per_row``), for a side that
    bends on grey and on its aimed plane (``SideBends.bend``): a coloured object touching the side from behind
    (a yellow board beside a white package, as grey nearly as bright as the yarn) hides the silhouette in grey
    on its rows, where the probe takes texture a pixel inside, while the blue plane shows the silhouette
    strongly on those rows and weakly on the others (``bench.conditions`` seed 504: grey 1.35 px, green 1.60,
    this 0.31)."""
    return _strongest_per_row(gray, rows, line_in_raw(line, rows, eye), side, line, eye)


def _side_points(plane: NDArray[np.float32], rows: NDArray[np.int64], guess: FloatArray, side: str,
                 line: EdgeLine) -> tuple[FloatArray, FloatArray, FloatArray]:
    """x, y, |contrast| (N,) of the edges near the line on one plane that have the silhouette's polarity and
    about its contrast. A package edge has both; a background edge that won a row where the silhouette is
    faint has neither as a rule, and is not evidence of a step."""
    found = find_edge_points(plane, rows, guess, side, refine_px=STRAIGHTNESS_SEARCH_PX,
                             offsets=wide_offsets(line.step_width_px))
    if len(found.x) < 20:
        return found.x[:0], found.y[:0], found.contrast[:0]
    on_line = np.abs(found.x - np.interp(found.y, rows.astype(float), guess)) < 1.0
    typical = median(found.contrast[on_line]) if on_line.sum() >= 10 else median(found.contrast)
    alike = (np.sign(found.contrast) == np.sign(typical)) & (np.abs(found.contrast) >= 0.5 * abs(typical))
    return found.x[alike], found.y[alike], np.abs(found.contrast[alike])


def side_bend_px(plane: NDArray[np.float32], rows: NDArray[np.int64], guess: FloatArray, side: str, line: EdgeLine,
                 eye: Eye) -> float:
    """``SideBends.bend`` of one side on one plane: inf where most rows show no edge of the silhouette near
    the line."""
    x, y, _ = _side_points(plane, rows, guess, side, line)
    if len(x) < 20:
        return float("inf")
    rx, ry = eye.rectify(x, y)
    return bend_px(rx, ry, line)


def _strongest_per_row(gray: Planes, rows: NDArray[np.int64], guess: FloatArray, side: str, line: EdgeLine,
                       eye: Eye) -> float:
    """The bend of the side made of each row's strongest edge over all planes (grey and each colour, in the
    same grey levels); inf where that shows the side on fewer than ``STRONGEST_ROWS`` of the rows, since a
    side that shows on only part of them could miss a step's rows."""
    best_x = np.full(len(rows), np.nan)
    best_c = np.zeros(len(rows))
    for plane in gray:
        x, y, contrast = _side_points(plane, rows, guess, side, line)
        k = np.searchsorted(rows, np.round(y).astype(np.int64))
        stronger = contrast > best_c[k]
        best_x[k[stronger]], best_c[k[stronger]] = x[stronger], contrast[stronger]
    shown = ~np.isnan(best_x)
    if shown.sum() < max(20, STRONGEST_ROWS * len(rows)):
        return float("inf")
    rx, ry = eye.rectify(best_x[shown], rows[shown].astype(float))
    return bend_px(rx, ry, line)


class SideBends:
    """How far each side of the package departs from its fitted line, in both eyes and for each of its
    alternatives (``edges.Silhouette.alternatives``), probed once each: the choice of sides
    (``silhouettes.consistent_sides``) and the shape rule (``bobbin._shape``) both read it.

    The probe looks at the middle 80 % of *all* the package's rows (``edges.bend_px``, px). The silhouette
    fit itself uses only the longest run of full-width rows, so a narrower part (the smaller of two merged
    packages, a sloughed layer) never reaches it; here every row is searched for the clear edge nearest the
    fitted line: the straight side of a sound cylinder or cone stays within about a tenth of a pixel of it,
    a step shows its height. A package too short to probe bends by 0.
    """

    def __init__(self, calib: StereoCalibration, packages: tuple[Region, Region], grays: tuple[Planes, Planes],
                 sils: tuple[Silhouette, Silhouette]) -> None:
        self._eyes = calib.eyes()
        self._packages, self._grays, self._sils = packages, grays, sils
        self._limit = ShapeRules().max_bend_px
        self._cache: dict[tuple[int, int, int, bool], float] = {}

    def bend(self, eye: int, side: int, alt: int, every_plane: bool = False) -> float:
        """Side ``side`` (0 left) of eye ``eye`` (0 left) as its alternative ``alt`` (0: the located one).

        ``every_plane``: where it bends beyond the limit, the straighter of that and ``every_plane_bend_px``.
        Asked for the shape rule's verdict on the sides chosen, never while choosing them: a side made of each
        row's strongest edge is a looser test, and among a side's alternatives it passed a line 2.4 px outside
        the one the strict probe keeps, which then stood as the outermost straight one (foreign sample c005 in
        its box grown by 15 %: +1.58 mm where the strict probe keeps +0.25 mm). Only beyond the limit, so that
        a straight side costs no more probes and its bend is the same number."""
        strict = self._probe(eye, side, alt, False)
        return min(strict, self._probe(eye, side, alt, True)) if every_plane and strict > self._limit else strict

    def _probe(self, eye: int, side: int, alt: int, every_plane: bool) -> float:
        key = (eye, side, alt, every_plane)
        if key not in self._cache:
            rows = probe_rows(self._packages[eye])
            sil, gray = self._sils[eye], self._grays[eye]
            if rows is None:
                self._cache[key] = 0.0
            else:
                if alt == 0:  # the located side: no need to find the alternatives
                    line, plane = (sil.left, sil.right)[side], (sil.planes or (gray[0],) * 2)[side]
                else:
                    line, plane = sil.alternatives[side][alt].line, sil.alternatives[side][alt].plane
                name, at = ("left", "right")[side], self._eyes[eye]
                self._cache[key] = (every_plane_bend_px(gray, rows, name, line, at) if every_plane
                                    else plane_bend_px(gray, plane, rows, name, line, at))
        return self._cache[key]

    def straight(self, eye: int, side: int, alt: int) -> bool:
        """Whether that side is within the shape rules' bend limit."""
        return self.bend(eye, side, alt) <= self._limit

    def worst(self, picks: Picks) -> tuple[float, str]:
        """The largest bend of the four sides chosen (per eye: left and right alternative), each probed on
        every plane where it bends beyond the limit, and which side that is ("the right eye's left side")."""
        bend, eye, side = max((self.bend(e, k, picks[e][k], every_plane=True), e, k) for e in (0, 1) for k in (0, 1))
        return bend, f"the {('left', 'right')[eye]} eye's {('left', 'right')[side]} side"


def profile_px(package: Region, parts: int = 4) -> float:
    """How far the coarse outline's sides depart from straight lines over the middle 80 % of its rows
    (px, worst side): the range of the median residual from a fitted line over ``parts`` stretches of
    rows, as ``edges.bend_px`` does at full resolution. It sees what the silhouette fit never looks at:
    rows narrower than the package's straight sides, e.g. the smaller of two merged packages."""
    rows, left, right = package.row_extent()
    n = len(rows)
    if n < 10 * parts:
        return 0.0
    keep = slice(int(0.1 * n), int(0.9 * n))
    y = rows[keep].astype(float)
    worst = 0.0
    for side in (left[keep], right[keep]):
        resid = side - np.polyval(np.polyfit(y, side, 1), y)
        medians = [median(chunk) for chunk in np.array_split(resid, parts)]
        worst = max(worst, max(medians) - min(medians))
    return worst
