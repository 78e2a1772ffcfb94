"""Long straight silhouette sides, found without closed contours (issue 10).

A package seen side-on is bounded by two long, nearly vertical straight lines (its silhouette sides); a
cone's sides lean towards each other, a tilted camera leans both. Texture (yarn, gravel, grass, brick),
shadows and shading give steps too, but short ones at scattered places: only a silhouette puts a step on
the *same* line through a hundred rows and more. So, on a reduced image:

1. ``step_response`` and ``step_ratio``: per row, the local maxima of a colour step across the row
   (difference of the mean colour just left and just right of each pixel, smoothed along the column),
   divided by the image's own texture level around them. Colour counts: a grey limb on a grey wall of
   another hue still steps.
2. ``find_sides``: a straight-line transform over slopes (dx/dy) of -0.2 ... 0.2: for each slope and
   column, the longest run of rows on which that ratio, averaged over a few rows along the line, stands
   out; short gaps bridged. No contour has to close, so a side that fades for a few rows, a neighbour touching the box
   or a background edge crossing the silhouette breaks nothing.

``app.core.vision.side_pairs`` pairs the sides into package outlines. Everything here is in the reduced image's
pixels; the caller scales.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from app.core.vision.kernels import kept_sides, longest_runs, sheared_side_by_side

FloatArray = NDArray[np.float64]

SLOPES = np.round(np.arange(-0.20, 0.2001, 0.01), 3)  # dx/dy: roll up to 3 deg plus a 9 deg cone's side
# A side may lose its step on up to twice this many consecutive rows (a fibre, a JPEG block, a crossing): ``_bridge``
# closes gaps of up to 2 * gap.
GAP_ROWS = 4
LONG_GAP_ROWS = 12  # ... or on up to twice this many where its background changes; stacked packages are further apart
ALONG_ROWS = 3  # the ratio is averaged over 2 x this + 1 rows along the line
ON_LINE_RATIO = 1.8  # ... and a row is on the line where that mean is at least this
MIN_STEP = 6.0  # colour levels: below this no step counts, however quiet the image
TEXTURE_FACTOR = 2.5  # a step point must stand this far above the median step of its neighbourhood


@dataclass(frozen=True)
class Side:
    """One straight side: ``x = x_mid + slope (y - y_mid)`` on rows ``y0 .. y1`` (reduced pixels).

    ``support`` is the fraction of those rows that hold a step point on the line.
    """

    slope: float
    x_mid: float
    y0: int
    y1: int
    support: float

    @property
    def y_mid(self) -> float:
        return 0.5 * (self.y0 + self.y1)

    @property
    def length(self) -> int:
        return self.y1 - self.y0 + 1

    def x_at(self, y: FloatArray | float) -> FloatArray:
        if isinstance(y, int | float):  # one row: plain floats (the pairing asks ~3000 times per box, issue 11)
            return np.float64(self.x_mid + self.slope * (float(y) - self.y_mid))  # type: ignore[return-value]
        return np.asarray(self.x_mid + self.slope * (np.asarray(y, float) - self.y_mid), float)


def step_response(image: NDArray[np.float32], half_width: int = 2, along_sigma: float = 3.0) -> NDArray[np.float32]:
    """(H, W) magnitude of the step across each row.

    ``image``: (H, W, C) or (H, W) float32. The step at x is the mean over x+1 .. x+half_width minus the
    mean over x-half_width .. x-1, smoothed along the column with a Gaussian of ``along_sigma`` rows;
    the magnitude is the norm over the colour channels.
    """
    across = np.zeros((1, 2 * half_width + 1), np.float32)
    across[0, :half_width] = -1.0 / half_width
    across[0, half_width + 1:] = 1.0 / half_width
    radius = int(np.ceil(3 * along_sigma))
    along = cv2.getGaussianKernel(2 * radius + 1, along_sigma).astype(np.float32)
    step = cv2.sepFilter2D(image, cv2.CV_32F, across.ravel(), along.ravel())
    magnitude = np.sqrt((step * step).sum(axis=2)) if step.ndim == 3 else np.abs(step)
    return np.asarray(magnitude, np.float32)


def step_ratio(magnitude: NDArray[np.float32], texture_window: int = 31) -> NDArray[np.float32]:
    """(H, W) the step magnitude over the texture's own level around it (the local median of the
    magnitude, never below ``MIN_STEP / TEXTURE_FACTOR``), at local maxima across the row (within
    +-2 px); 0 elsewhere. Capped at 2 x ``TEXTURE_FACTOR`` so that one glaring row cannot carry a line."""
    m = magnitude
    peak = np.zeros(m.shape, bool)
    core = m[:, 2:-2]
    peak[:, 2:-2] = (core >= m[:, 1:-3]) & (core >= m[:, 3:-1]) & (core > m[:, :-4]) & (core > m[:, 4:])
    # The median filter wants uint8: the magnitude is scaled to it and back.
    scale = 255.0 / max(float(m.max()), 1e-6)
    level = cv2.medianBlur(np.clip(m * scale, 0, 255).astype(np.uint8), texture_window | 1).astype(np.float32) / scale
    ratio = m / np.maximum(level, MIN_STEP / TEXTURE_FACTOR)
    return np.where(peak, np.minimum(ratio, 2.0 * TEXTURE_FACTOR), 0.0).astype(np.float32)


def _bridge(hits: NDArray[np.bool_], gap: int) -> NDArray[np.bool_]:
    """Fill runs of at most ``2 * gap`` False rows between True rows, column by column (axis 0).

    A closing (dilation, then erosion) by a (2 gap + 1)-row kernel: the dilation from either side of a gap covers
    ``gap`` rows, so a gap of up to twice that closes. The border is zero for both, so the erosion also clears the
    True rows within ``gap`` of the map's top and bottom: a run that reaches a map's edge loses its last rows there.
    Tried on 2026-12-24 with OpenCV's default border, which keeps them (docs/benchmarks.md): whole frames of the
    foreign sample fell from 13 to 8 measured, with three sound readings of no bobbin (which pairs came first moved in
    most boxes; not looked into further). The side search's thresholds were all chosen with this border; it stays
    until they are chosen again with the other."""
    if gap <= 0:
        return hits
    kernel = np.ones((2 * gap + 1, 1), np.uint8)
    closed = cv2.morphologyEx(hits.astype(np.uint8), cv2.MORPH_CLOSE, kernel, borderType=cv2.BORDER_CONSTANT,
                              borderValue=0)
    return closed.astype(bool)


def find_sides(ratio: NDArray[np.float32], min_length: int, max_sides: int = 60) -> list[Side]:
    """Long straight near-vertical sides through the step points (H, W), longest first.

    For every slope in ``SLOPES`` the point map is sheared so that lines of that slope become columns
    (a point within a pixel of the line counts); per column the longest run of rows with points, gaps of
    up to twice ``GAP_ROWS`` bridged. Sides shorter than ``min_length`` rows, or on which fewer than 60 % of the
    rows carry a point, are dropped; of sides that nearly coincide (within 2 px over their common rows)
    only the longest is kept.
    """
    h, w = ratio.shape
    wide_ratio = cv2.dilate(ratio, np.ones((1, 3), np.uint8))
    wide = wide_ratio >= TEXTURE_FACTOR
    yc = (h - 1) / 2.0
    ys = np.arange(h)
    # Every slope's sheared map side by side in one (H, slopes x W) image: the filters below work on each
    # column alone (a vertical box, a vertical closing, runs down a column), so one call for all slopes gives
    # what one call per slope gave, without 80 rounds of small calls (issue 11).
    n = len(SLOPES)
    shift = np.round(SLOPES[:, None] * (ys - yc)[None, :]).astype(np.int64)  # (slopes, H)
    side_by_side = sheared_side_by_side(np.ascontiguousarray(wide_ratio, np.float32), shift)
    # A row is on the line where the ratio, averaged over a few rows along it, stands out.
    along = cv2.blur(side_by_side, (1, 2 * ALONG_ROWS + 1), borderType=cv2.BORDER_REPLICATE)
    on_line = along >= ON_LINE_RATIO
    # Twice: with short gaps bridged, and with the longer gaps where the background behind a side changes (a
    # shadow ending, a texture patch as bright as the yarn); the support test below keeps a bridged run honest.
    found = []  # per gap: (slope index, column, run length, run end) of every ridge
    for which, gap in enumerate((GAP_ROWS, LONG_GAP_ROWS)):
        length, end = (a.reshape(n, w) for a in longest_runs(np.ascontiguousarray(_bridge(on_line, gap))))
        # Local maxima of the run length across each slope's columns: one side per ridge.
        ridge = ((length >= min_length) & (length >= np.roll(length, 1, axis=1))
                 & (length >= np.roll(length, -1, axis=1)))
        k, x = np.nonzero(ridge)
        found.append((k, x, np.full(len(k), which), length[k, x], end[k, x]))
    k, x, g, length, end = (np.concatenate(parts) for parts in zip(*found, strict=True))
    if len(k) == 0:
        return []
    # The sides in the order a loop over slopes, then gaps, then columns finds them (one array pass, issue 11: the
    # loop built thousands of tuples a box); then longest first, as found among equally long ones.
    found_order = np.lexsort((x, g, k))
    k, x, length, end = k[found_order], x[found_order], length[found_order], end[found_order]
    order = np.argsort(-length, kind="stable")
    cand = np.column_stack([SLOPES[k], x, end - length + 1, end]).astype(np.float64)[order]
    keep, support, x_mid = kept_sides(np.ascontiguousarray(wide), cand[:, 0].copy(), cand[:, 1].copy(),
                                      cand[:, 2].astype(np.int64), cand[:, 3].astype(np.int64), float(yc),
                                      int(min_length), int(max_sides))
    return [Side(float(cand[k, 0]), float(m), int(cand[k, 2]), int(cand[k, 3]), float(sup))
            for k, sup, m in zip(keep, support, x_mid, strict=True)]
