"""Bobbin localisation from pairs of long straight silhouette sides (issue 10).

The cell localiser (``localise``) needs the package to come out of an edge map as one closed cell; on
photographed backgrounds (gravel, grass, brick), shadows on the wall and yarn close in colour to the
wall the cell breaks up or leaks, and nothing is found. This localiser needs no closed contour: it finds
the package's two straight sides (``sides``), pairs them, and scores each pair by what a bobbin shows:
sides that run through nearly all their rows, an end face closing the pair, and a core stub on its axis.
``measure`` uses it where the cell localiser finds no measurable bobbin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from app.core.vision.kernels import end_closures, end_tables
from app.core.vision.localise import WORK_SCALE, Candidate, Region, Roi
from app.core.vision.sides import TEXTURE_FACTOR, Side, find_sides, step_ratio, step_response

FloatArray = NDArray[np.float64]

MIN_PACKAGE_WIDTH_PX = 40  # full-resolution pixels: a 20 mm package radius at 1500 mm
MAX_AXIS_SLOPE = 0.09  # dx/dy of the axis: 3 deg of roll, plus the perspective of a pitched camera
MAX_TAPER = 0.36  # difference of the two sides' slopes: a 9 deg cone's sides lean 0.16 each
MIN_OVERLAP = 0.6  # the two sides share this fraction of the shorter one's rows
MIN_SPAN_COVER = 0.4  # with the rows fixed by the other eye, each side holds at least this fraction of them
END_REACH = 0.45  # an end face's outline lies within this fraction of the width above or below the side's end


@dataclass(frozen=True)
class Evidence:
    """What made a pair of sides a package: each in [0, 1]."""

    sides: float  # mean support of the two sides (rows with a step on the line)
    coverage: float  # the shared rows over the longer side's rows: a texture line pairs with a part only
    ends: float  # the better-closed of the two end faces (``_end_closures``)
    core: float  # 1 where a narrower coaxial pair (the core tube) stands above or below, else 0

    @property
    def score(self) -> float:
        """The bobbin score: a plain box with perfect sides and ends scores 0.7, a bobbin 1.0."""
        return self.coverage * (0.4 * self.sides + 0.3 * self.ends + 0.3 * self.core)


@dataclass(frozen=True)
class _Pair:
    left: Side
    right: Side
    y0: int
    y1: int
    evidence: Evidence


@dataclass(frozen=True)
class SideMaps:
    """The reduced image's step maps, across rows (for sides) and across columns (for end faces)."""

    scale: float
    across: NDArray[np.float32]  # step ratio across each row (H, W)
    along: NDArray[np.float32]  # step ratio across each column (H, W)
    ends: tuple[NDArray[np.uint8], NDArray[np.int64]]  # ``along``'s steps as end faces are looked for (``end_tables``)

    @classmethod
    def of(cls, image: NDArray[np.uint8], scale: float = WORK_SCALE) -> SideMaps:
        small = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA).astype(np.float32)
        across = step_ratio(step_response(small))
        turned = np.ascontiguousarray(np.swapaxes(small, 0, 1))
        along = np.ascontiguousarray(step_ratio(step_response(turned)).T)
        return cls(scale, across, along, end_tables(along, TEXTURE_FACTOR))


def _end_closures(maps: SideMaps, xl: FloatArray, xr: FloatArray, y_end: NDArray[np.int64]) -> FloatArray:
    """How clearly an end face closes each pair, in [0, 1]: the pair whose sides stand at columns ``xl[k]`` and
    ``xr[k]`` on row ``y_end[k]`` (reduced pixels).

    The end's outline is ``y = y_end + sign b sqrt(1 - t^2)`` across the width (t: -1 at one side, +1 at
    the other; b: the end's apparent height, 0 ... END_REACH x width; either sign: an end seen from
    above or below). For each curve, the fraction of columns with a step across the column within a
    pixel of it; the best curve is then compared with the texture's own density of such steps around
    the end, so that busy texture does not close a pair by chance: (best - density) / (1 - density).
    Compiled, all pairs in one call (issue 11).
    """
    return end_closures(*maps.ends, np.ascontiguousarray(xl, np.float64), np.ascontiguousarray(xr, np.float64),
                        np.ascontiguousarray(y_end, np.int64), END_REACH)


def _pairs(sides: list[Side], maps: SideMaps, min_rows: int) -> list[_Pair]:
    """Every pair of sides that can be one package's silhouette on the rows they share (at least
    ``MIN_OVERLAP`` of the shorter side's and ``min_rows``)."""
    arr = _SideArrays.of(sides)
    a, b = np.nonzero(arr.x_mid[None, :] > arr.x_mid[:, None])  # a left of b; row-major: a outer, b inner
    y0, y1 = np.maximum(arr.y0[a], arr.y0[b]), np.minimum(arr.y1[a], arr.y1[b])
    length = arr.y1 - arr.y0 + 1
    shared = y1 - y0 + 1
    keep = shared >= np.maximum(min_rows, MIN_OVERLAP * np.minimum(length[a], length[b]))
    a, b, y0, y1 = a[keep], b[keep], y0[keep], y1[keep]
    return _paired(sides, arr, maps, a, b, y0, y1, shared[keep] / np.maximum(length[a], length[b]))


def _span_pairs(sides: list[Side], maps: SideMaps, span: tuple[int, int]) -> list[_Pair]:
    """Pairs of sides that can be the package on the rows ``span`` (reduced pixels), which another view
    has fixed: each side must hold at least ``MIN_SPAN_COVER`` of those rows (a side may fade where its
    background changes), and the pair takes the whole span."""
    y0, y1 = span
    arr = _SideArrays.of(sides)
    cover = np.maximum(0, np.minimum(arr.y1, y1) - np.maximum(arr.y0, y0) + 1) / (y1 - y0 + 1)
    usable = cover >= MIN_SPAN_COVER
    a, b = np.nonzero(usable[:, None] & usable[None, :] & (arr.x_mid[None, :] > arr.x_mid[:, None]))
    rows = np.full(len(a), y0, np.int64), np.full(len(a), y1, np.int64)
    return _paired(sides, arr, maps, a, b, *rows, 0.5 * (cover[a] + cover[b]))


@dataclass(frozen=True)
class _SideArrays:
    """The sides' lines as arrays, for testing hundreds of pairs at once (issue 11: one call per pair and side
    took a quarter of a right eye's side search)."""

    slope: FloatArray
    x_mid: FloatArray
    y_mid: FloatArray
    y0: NDArray[np.int64]
    y1: NDArray[np.int64]
    support: FloatArray

    @classmethod
    def of(cls, sides: list[Side]) -> _SideArrays:
        def column(name: str, dtype: type) -> NDArray[Any]:
            return np.array([getattr(s, name) for s in sides], dtype)

        return cls(column("slope", float), column("x_mid", float), column("y_mid", float), column("y0", np.int64),
                   column("y1", np.int64), column("support", float))

    def x_at(self, k: NDArray[np.int64], y: FloatArray) -> FloatArray:
        """Column of side ``k`` at row ``y``, element by element as they broadcast (``Side.x_at``, the same
        arithmetic)."""
        return np.asarray(self.x_mid[k] + self.slope[k] * (y - self.y_mid[k]), float)


def _paired(sides: list[Side], arr: _SideArrays, maps: SideMaps, a: NDArray[np.int64], b: NDArray[np.int64],
            y0: NDArray[np.int64], y1: NDArray[np.int64], coverage: FloatArray) -> list[_Pair]:
    """Sides ``a[i]`` (left) and ``b[i]`` as one package on rows ``y0[i] .. y1[i]``, with its evidence, in the order
    given; dropped where the axis leans or the sides taper too much, the pair is too narrow, or another side runs
    between them (``_crossed``)."""
    slope_a, slope_b = arr.slope[a], arr.slope[b]
    mid = 0.5 * (y0 + y1)
    xa, xb = arr.x_at(a, mid), arr.x_at(b, mid)
    keep = ((np.abs(0.5 * (slope_a + slope_b)) <= MAX_AXIS_SLOPE) & (np.abs(slope_a - slope_b) <= MAX_TAPER)
            & (xb - xa >= MIN_PACKAGE_WIDTH_PX * maps.scale))
    k = np.flatnonzero(keep)
    k = k[~_crossed(arr, a[k], b[k], y0[k], y1[k], xa[k], xb[k])]
    top, bottom = y0[k], y1[k]
    ends = np.maximum(_end_closures(maps, arr.x_at(a[k], top.astype(float)), arr.x_at(b[k], top.astype(float)), top),
                      _end_closures(maps, arr.x_at(a[k], bottom.astype(float)), arr.x_at(b[k], bottom.astype(float)),
                                    bottom))
    pairs = []
    for n, i in enumerate(k):
        left, right = sides[a[i]], sides[b[i]]
        pairs.append(_Pair(left, right, int(top[n]), int(bottom[n]),
                           Evidence(0.5 * (left.support + right.support), float(coverage[i]), float(ends[n]), 0.0)))
    return pairs


def _crossed(arr: _SideArrays, a: NDArray[np.int64], b: NDArray[np.int64], y0: NDArray[np.int64],
             y1: NDArray[np.int64], xa: FloatArray, xb: FloatArray) -> NDArray[np.bool_]:
    """Per pair, whether another clear side runs between ``a`` and ``b`` (at ``xa``, ``xb`` on the middle row) over
    most of their shared rows: then the pair spans two objects (one bobbin's left side and its neighbour's right
    side), not one package. (pairs, sides) at once."""
    mid = 0.5 * (y0 + y1)
    margin = 0.1 * (xb - xa)
    every = np.arange(len(arr.slope))
    xs = arr.x_at(every[None, :], mid[:, None])  # (pairs, sides): every side on each pair's middle row
    between = (xa[:, None] + margin[:, None] < xs) & (xs < xb[:, None] - margin[:, None])
    along = (np.minimum(arr.y1[None, :], y1[:, None]) - np.maximum(arr.y0[None, :], y0[:, None])
             >= 0.8 * (y1 - y0)[:, None])
    other = (every[None, :] != a[:, None]) & (every[None, :] != b[:, None]) & (arr.support >= 0.8)[None, :]
    return np.asarray((between & along & other).any(axis=1), bool)


def _with_cores(pairs: list[_Pair]) -> list[_Pair]:
    """The pairs that are not another pair's core stub (``_core_of``), each with ``core`` evidence where it has
    one."""
    if not pairs:
        return pairs
    has_core = np.zeros(len(pairs), bool)
    is_stub = np.zeros(len(pairs), bool)
    for i, j in zip(*_core_of(pairs), strict=True):
        # Only a stub with clean sides is evidence of a core; any stub is no package candidate (a stub whose
        # sides hold on 77-79 % of their rows was measured as the package of a bobbin cut by the image's top
        # border: 21.8 mm for 107.7 mm, issue 10).
        clean_stub = pairs[j].evidence.sides >= CLEAN_STUB_SIDES
        has_core[i] = has_core[i] or clean_stub
        is_stub[j] = is_stub[j] or clean_stub or _closed_package(pairs[i])
    return [replace(p, evidence=replace(p.evidence, core=1.0)) if has_core[k] else p
            for k, p in enumerate(pairs) if not is_stub[k]]


OUTLINE_COVERAGE = 0.6  # a pair whose sides share less of their rows (``Evidence.coverage``) has no stub (``_core_of``)
STUB_INSIDE_SHARE = 0.5  # at most this share of a core stub's rows lies among its package's rows (``_core_of``)
CLEAN_STUB_SIDES = 0.8  # a stub whose sides hold on this share of its rows is evidence of a core (``Evidence.core``)
CLOSED_PACKAGE_ENDS = 0.5  # an end face closes a pair this well (``_end_closures``): the pair is one object's outline


def _closed_package(pair: _Pair) -> bool:
    """Whether ``pair`` is clearly one package: clean sides and an end face that closes them. Next to such a pair a
    narrower one on its axis at its end is its core stub even where the stub's own sides are not clean; next to a
    pair that spans two objects (a package and a neighbour) it may be the package itself."""
    return pair.evidence.sides >= CLEAN_STUB_SIDES and pair.evidence.ends >= CLOSED_PACKAGE_ENDS


def _core_of(pairs: list[_Pair]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """(i, j) where pair ``j`` is pair ``i``'s core tube: narrower (0.12-0.7 of its width), on the same axis (within
    0.05 of its width), just above or below it, and beyond its end (the comment on ``shorter``). Every pair against
    every other at once (issue 11: one call per pair of pairs took 0.2 s of a box's left-eye search), row-major in
    (i, j)."""
    left = _SideArrays.of([p.left for p in pairs])
    right = _SideArrays.of([p.right for p in pairs])
    every = np.arange(len(pairs))
    y0 = np.array([p.y0 for p in pairs], np.int64)
    y1 = np.array([p.y1 for p in pairs], np.int64)
    coverage = np.array([p.evidence.coverage for p in pairs], float)
    mid = 0.5 * (y0 + y1)
    width = right.x_at(every, mid) - left.x_at(every, mid)
    # First as (n, n) matrices, which are cheap: [i, j] where j may be i's stub (narrower, ending near one of i's
    # ends); then the exact rule on those alone.
    reach = 0.5 * END_REACH * width
    ratio = width[None, :] / width[:, None]
    near_top = (y0[None, :] < y0[:, None]) & (np.abs(y1[None, :] - y0[:, None]) <= reach[:, None])
    near_bottom = (y1[None, :] > y1[:, None]) & (np.abs(y0[None, :] - y1[:, None]) <= reach[:, None])
    i, j = np.nonzero((ratio >= 0.12) & (ratio <= 0.7) & (near_top | near_bottom))
    reach = reach[i]  # the end face may hide the stub's first rows
    narrower = (0.12 * width[i] <= width[j]) & (width[j] <= 0.7 * width[i])
    above = (y0[j] < y0[i]) & (y0[i] - reach <= y1[j]) & (y1[j] <= y0[i] + reach)
    below = (y1[j] > y1[i]) & (y1[i] - reach <= y0[j]) & (y0[j] <= y1[i] + reach)
    # A stub stands beyond one package's end. It is no taller than the package (a tube stands out by a fraction
    # of the package's height), most of its rows lie outside the package's, and the package's sides share most
    # of their rows (sides that run on well past them are a post's or a neighbour's, no one outline). Else the
    # wide pair spans two objects and the narrow one may be the package: foreign c001 and c005 in boxes grown by
    # 15-30 %, where on grass and gravel pairs of a post's and a neighbour's sides (or two neighbours'), closed by
    # the texture, demoted the package between them as their stub.
    shorter = y1[j] - y0[j] <= y1[i] - y0[i]
    inside = np.maximum(0, np.minimum(y1[i], y1[j]) - np.maximum(y0[i], y0[j]) + 1)
    beyond = inside <= STUB_INSIDE_SHARE * (y1[j] - y0[j] + 1)
    outline = coverage[i] >= OUTLINE_COVERAGE
    keep = narrower & (above | below) & shorter & beyond & outline
    i, j, above, reach = i[keep], j[keep], above[keep], reach[keep]
    y = np.where(above, y1[j], y0[j]).astype(float)
    axis = 0.5 * (left.x_at(i, y) + right.x_at(i, y))
    on_axis = np.abs(0.5 * (left.x_at(j, y) + right.x_at(j, y)) - axis) <= 0.05 * width[i]
    return i[on_axis], j[on_axis]


def _mask_region(pair: _Pair, scale: float, offset: tuple[int, int], shape: tuple[int, int]) -> Region:
    """The pair's package as a full-resolution Region: the quadrilateral between its sides over its rows. In
    plain floats, not small arrays (issue 11: a right eye's search band makes hundreds of these per pair tried);
    the mask is drawn when first asked for (``_Quad``)."""
    s = 1.0 / scale
    shift = 0.5 * s - 0.5  # reduced pixel centres to full-resolution ones
    top, bottom = pair.y0 - 0.5, (pair.y1 + 1.0) - 0.5
    poly = [(float(pair.left.x_at(top)) * s + shift, top * s + shift),
            ((float(pair.right.x_at(top)) + 1.0) * s + shift, top * s + shift),
            ((float(pair.right.x_at(bottom)) + 1.0) * s + shift, bottom * s + shift),
            (float(pair.left.x_at(bottom)) * s + shift, bottom * s + shift)]
    h, w = shape
    xs, ys = [x for x, _ in poly], [y for _, y in poly]
    x0 = min(max(math.floor(min(xs)), 0), w - 1)
    x1 = min(max(math.ceil(max(xs)), x0 + 1), w)
    y0 = min(max(math.floor(min(ys)), 0), h - 1)
    y1 = min(max(math.ceil(max(ys)), y0 + 1), h)
    return Region((x0 + offset[0], y0 + offset[1], x1 - x0, y1 - y0), _Quad((y1 - y0, x1 - x0), (x0, y0), tuple(poly)))


@dataclass(frozen=True)
class _Quad:
    """A pair's quadrilateral, drawn into a mask of ``shape`` when a Region first needs it."""

    shape: tuple[int, int]  # (h, w)
    origin: tuple[int, int]  # the mask's (x, y) in the polygon's coordinates
    corners: tuple[tuple[float, float], ...]  # (x, y)

    def __call__(self) -> NDArray[np.uint8]:
        mask = np.zeros(self.shape, np.uint8)
        cv2.fillConvexPoly(mask, np.round(np.array(self.corners) - self.origin).astype(np.int32), 255)
        return mask


# A side's line is good to about a reduced pixel (4 px) plus its slope quantisation over its length.
OUTLINE_PX = 8
ROI_PAD_PX = 32  # the step maps reach this far beyond an ROI, so that a side on its very border is found
NEAR_DUPLICATE = 0.8  # two pairs each covering this much of the other are one outline


def locate_pairs(image: NDArray[np.uint8], roi: Roi | None = None, min_height_px: int = 80,
                 min_score: float = 0.0, distinct: bool = True, span: tuple[int, int] | None = None
                 ) -> list[Candidate]:
    """Every package-like pair of silhouette sides in the image (or inside ``roi``), best first.

    ``image``: (H, W, 3) BGR or (H, W) grey raw image. Coordinates in the result are full-resolution
    raw pixels of the whole image. A pair is kept where its score (``Evidence.score``) reaches
    ``min_score``. An ROI is a hint: the maps reach ``ROI_PAD_PX`` beyond it, a pair must lie mostly
    inside it, and inside it the larger of two pairs of similar score comes first (the box was drawn
    around one bobbin; texture pairs and a neighbour's part are smaller). With ``distinct`` (the
    default) a pair lying mostly inside a better one is dropped in a whole image, and inside an ROI only a
    near-duplicate of a better one (``NEAR_DUPLICATE``). ``span``: (first, last) raw rows the
    package occupies where the other eye has fixed them (the right eye's search): sides then need to hold
    only part of those rows, and every pair takes all of them.
    """
    h_img, w_img = image.shape[:2]
    offset = (0, 0)
    if roi is not None:
        roi.check_inside(w_img, h_img)
        x0, y0 = max(roi.x - ROI_PAD_PX, 0), max(roi.y - ROI_PAD_PX, 0)
        x1, y1 = min(roi.x + roi.w + ROI_PAD_PX, w_img), min(roi.y + roi.h + ROI_PAD_PX, h_img)
        image = image[y0:y1, x0:x1]
        offset = (x0, y0)
    maps = SideMaps.of(image)
    min_rows = max(int(min_height_px * maps.scale), 8)
    sides = find_sides(maps.across, min_length=min_rows)
    if span is None:
        pairs = _with_cores(_pairs(sides, maps, min_rows))
    else:  # with the rows fixed by the other eye there is no stub to tell from a package
        h_small = maps.across.shape[0]
        lo = int(np.clip(round((span[0] - offset[1]) * maps.scale), 0, h_small - 1))
        hi = int(np.clip(round((span[1] - offset[1]) * maps.scale), lo, h_small - 1))
        pairs = _span_pairs(sides, maps, (lo, hi))
    found = []
    pair_of: dict[int, _Pair] = {}
    for pair in pairs:
        if pair.evidence.score < min_score:
            continue
        region = _mask_region(pair, maps.scale, offset, image.shape[:2])
        if roi is not None and _overlap_of(region.bbox, (roi.x, roi.y, roi.w, roi.h)) < 0.7:
            continue
        found.append(Candidate(package=region, score=pair.evidence.score, outline_px=OUTLINE_PX))
        pair_of[id(found[-1])] = pair
    if roi is None:
        found.sort(key=lambda c: -c.score)
    else:
        found.sort(key=lambda c: -c.score * np.sqrt(c.bbox[2] * c.bbox[3]))
    # One candidate per object: a pair that lies mostly inside a better one is a part of it (a texture
    # line paired with a silhouette, a side cut short).
    if not distinct:
        return found  # the right eye's search (``span``): its outlines' scores are never reported
    # Inside an ROI, which holds one bobbin, the pairs nested in a better one stay: where the best pairs one
    # of the package's sides with a neighbour's or a post's, the package is a pair inside it (issue 10: this
    # took the boxes grown by 15 % from 6 to 10 frames of 16 measured); only near-duplicates go.
    kept = [found[k] for k in _distinct([c.bbox for c in found], nested=roi is not None)]
    # A side may run on past its package's end along a collinear edge of the wall or the core; the
    # package ends where an end face closes the pair best.
    pairs = [_trimmed(pair_of[id(cand)], maps) for cand in kept]
    trimmed = []
    for cand, pair, evidence in zip(kept, pairs, _outline_evidence(pairs, maps), strict=True):
        outline, cored = _reported(evidence)
        trimmed.append(replace(cand, package=_mask_region(pair, maps.scale, offset, image.shape[:2]),
                               outline_score=outline, cored_score=cored))
    return trimmed


def _reported(evidence: Evidence) -> tuple[float, float | None]:
    """``Candidate``'s reported scores for an outline with this evidence (``outline_score``, ``cored_score``): as it
    is, and with a core tube on its axis where it has none."""
    return evidence.score, None if evidence.core >= 1.0 else replace(evidence, core=1.0).score


def _outline_evidence(pairs: list[_Pair], maps: SideMaps) -> list[Evidence]:
    """The evidence of each outline handed over (``pairs``, trimmed), on its own rows.

    ``Side.support`` counts a side's whole length, and a side may run on past its package along a collinear edge of
    the wall, the core or a shadow (on the foreign sample, in boxes grown by 15 %, pairs 1.2-1.5x the package's
    height, trimmed by ``_trimmed`` to it): here each side's support is counted on the pair's rows, as
    ``sides.find_sides`` counts it (a step point within a pixel of the line). The end faces are the pair's own
    (``_trimmed`` gives a trimmed pair the closure at its new ends); coverage and core are the pair's."""
    y0 = np.array([p.y0 for p in pairs], np.int64)
    y1 = np.array([p.y1 for p in pairs], np.int64)
    support = [_supports(maps.across, _SideArrays.of([getattr(p, side) for p in pairs]), y0, y1)
               for side in ("left", "right")]
    return [replace(pair.evidence, sides=0.5 * float(support[0][k] + support[1][k])) for k, pair in enumerate(pairs)]


def _supports(ratio: NDArray[np.float32], sides: _SideArrays, y0: NDArray[np.int64], y1: NDArray[np.int64]
              ) -> FloatArray:
    """Per side ``k``: the share of its rows ``y0[k] .. y1[k]`` (those whose line point lies in the map) that hold a
    step point on its line, a ratio of at least ``TEXTURE_FACTOR`` within a pixel of it (``find_sides``' ``wide``
    map). Every side in one gather: a whole image keeps about a hundred pairs."""
    if len(y0) == 0:
        return np.zeros(0)
    h, w = ratio.shape
    counts = np.maximum(y1 - y0 + 1, 0)
    k = np.repeat(np.arange(len(y0)), counts)
    rows = np.repeat(y0, counts) + (np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts))
    x = np.rint(sides.x_at(k, rows.astype(float))).astype(np.int64)
    inside = (rows >= 0) & (rows < h) & (x >= 0) & (x < w)
    k, rows, x = k[inside], rows[inside], x[inside]
    near = np.max([ratio[rows, np.clip(x + d, 0, w - 1)] for d in (-1, 0, 1)], axis=0) >= TEXTURE_FACTOR
    total = np.bincount(k, minlength=len(y0))
    return np.asarray(np.bincount(k, weights=near, minlength=len(y0)) / np.maximum(total, 1), np.float64)


TRIM_REACH = 0.4  # an end is looked for this fraction of the pair's rows in from each of its ends
TRIM_GAIN = 0.15  # ... and moved only where it closes the pair this much better than where the sides stop


def _trimmed(pair: _Pair, maps: SideMaps) -> _Pair:
    """The pair with its first and last rows moved in to where an end face closes it best, its ``ends`` evidence
    the closure at its new ends."""
    n = pair.y1 - pair.y0 + 1
    reach = int(TRIM_REACH * n)

    def best_end(rows: NDArray[np.int64]) -> tuple[int, float]:
        """The row of ``rows`` (from the side's end inwards) where an end face closes the pair best, or the side's
        end ``rows[0]``; and the closure there."""
        ys = rows.astype(float)
        closure = _end_closures(maps, pair.left.x_at(ys), pair.right.x_at(ys), rows)
        best = int(np.argmax(closure)) if closure.max() >= closure[0] + TRIM_GAIN else 0
        return int(rows[best]), float(closure[best])

    (y0, top), (y1, bottom) = (best_end(np.arange(pair.y0, pair.y0 + reach + 1)),
                               best_end(np.arange(pair.y1, pair.y1 - reach - 1, -1)))
    if (y0, y1) == (pair.y0, pair.y1) or y1 - y0 < 0.5 * n:
        return pair
    return replace(pair, y0=y0, y1=y1, evidence=replace(pair.evidence, ends=max(top, bottom)))


def _distinct(boxes: list[tuple[int, int, int, int]], nested: bool) -> list[int]:
    """Indices of the boxes kept, best first, where each box is dropped that overlaps a kept better one: with
    ``nested`` (inside an ROI) where each covers ``NEAR_DUPLICATE`` of the other, else where the kept one covers
    0.3 of it. The same choice as testing each box against the kept ones with ``_overlap_of`` (the same integer
    arithmetic and one division), as one (n, n) matrix: a window holds up to about 700 pairs, and the
    test pair by pair took half of ``locate_pairs``' time in a patrol box (issue 11)."""
    if not boxes:
        return []
    b = np.array(boxes, np.int64)
    x0, y0, x1, y1 = b[:, 0], b[:, 1], b[:, 0] + b[:, 2], b[:, 1] + b[:, 3]
    ix = np.maximum(0, np.minimum(x1[:, None], x1[None, :]) - np.maximum(x0[:, None], x0[None, :]))
    iy = np.maximum(0, np.minimum(y1[:, None], y1[None, :]) - np.maximum(y0[:, None], y0[None, :]))
    covered = (ix * iy) / np.maximum(b[:, 2] * b[:, 3], 1)[:, None]  # [i, j]: the fraction of box i that j covers
    clash = np.minimum(covered, covered.T) >= NEAR_DUPLICATE if nested else covered >= 0.3
    kept: list[int] = []
    dropped = np.zeros(len(boxes), bool)
    for i in range(len(boxes)):
        if not dropped[i]:
            kept.append(i)
            dropped |= clash[:, i]  # every box that this kept one rules out
    return kept


def _overlap_of(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> float:
    """The fraction of box ``a`` that box ``b`` covers."""
    ix = max(0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    iy = max(0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    return ix * iy / max(a[2] * a[3], 1)


