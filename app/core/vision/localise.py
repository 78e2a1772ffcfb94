"""Bobbin localisation: contours, then the centroid-distance template match of the paper (Sec. 3.2, 4.2).

The paper finds edges with structured forests (a model file that OpenCV does not ship). Here:

1. Canny edges of a half-size image, on gradients built to respond to long sharp steps only (see
   ``_step_gradients``: the cross-wound texture and the shading of the limb do not cut the package),
   in whichever colour channel steps most. The edges cut the image into cells; the yarn package is one
   cell, because nothing behind it can cross it.
2. For every cell large enough, the centroid-distance sequence of its convex hull (the hull ignores
   ragged stretches where texture edges nibble at a dark limb), after scaling to its bounding box so
   that the match does not depend on the bobbin's size or aspect.
3. The normalised cross-correlation of that sequence with the bobbin template, maximised over circular
   shifts (a contour's start point is arbitrary): the four-peak profile of the paper's Fig. 6.
Localisation only has to be right to a few pixels; the precise silhouette comes from ``edges``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from app.core.vision.errors import InputError

FloatArray = NDArray[np.float64]
SEQUENCE_LENGTH = 128
WORK_SCALE = 0.25  # localisation runs on a quarter-size image: 16x fewer pixels, and the yarn texture blurs out


@dataclass(frozen=True)
class Roi:
    """A pixel box in the raw (unrectified) left image: x, y, width, height."""

    x: int
    y: int
    w: int
    h: int

    def as_list(self) -> list[int]:
        return [self.x, self.y, self.w, self.h]

    @classmethod
    def parse(cls, text: str) -> Roi:
        parts = text.split(",")
        if len(parts) != 4:
            raise InputError(f"ROI {text!r} must be X,Y,W,H (four integers)")
        try:
            x, y, w, h = (int(p) for p in parts)
        except ValueError as exc:
            raise InputError(f"ROI {text!r} must be X,Y,W,H (four integers)") from exc
        if w <= 0 or h <= 0:
            raise InputError(f"ROI {text!r} must have a positive width and height")
        return cls(x, y, w, h)

    def grown(self, fraction: float, width: int, height: int) -> Roi:
        """The box grown by ``fraction`` of its width and height on every side, clipped to a (width x height)
        image."""
        gx, gy = round(self.w * fraction), round(self.h * fraction)
        x0, y0 = max(self.x - gx, 0), max(self.y - gy, 0)
        x1, y1 = min(self.x + self.w + gx, width), min(self.y + self.h + gy, height)
        return Roi(x0, y0, x1 - x0, y1 - y0)

    def contains(self, x: float, y: float) -> bool:
        return self.x <= x < self.x + self.w and self.y <= y < self.y + self.h

    def check_inside(self, width: int, height: int) -> None:
        if self.x < 0 or self.y < 0 or self.x + self.w > width or self.y + self.h > height:
            raise InputError(
                f"ROI {self.x},{self.y},{self.w},{self.h} lies outside the {width}x{height} image"
            )


def centroid_distance_sequence(contour: NDArray[np.int32] | FloatArray, n: int = SEQUENCE_LENGTH) -> FloatArray:
    """(n,) zero-mean, unit-variance centroid distances along the bbox-normalised contour (N, 1, 2)."""
    pts = np.asarray(contour, float).reshape(-1, 2)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = np.where(hi - lo > 0, hi - lo, 1.0)
    pts = (pts - lo) / span
    closed = np.vstack([pts, pts[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    if arc[-1] <= 0:
        return np.zeros(n)
    s = np.linspace(0.0, arc[-1], n, endpoint=False)
    x = np.interp(s, arc, closed[:, 0])
    y = np.interp(s, arc, closed[:, 1])
    m = cv2.moments(pts.astype(np.float32).reshape(-1, 1, 2))
    if abs(m["m00"]) > 1e-12:
        cx, cy = m["m10"] / m["m00"], m["m01"] / m["m00"]
    else:
        cx, cy = float(x.mean()), float(y.mean())
    d = np.hypot(x - cx, y - cy)
    sd = d.std()
    return (d - d.mean()) / sd if sd > 0 else np.zeros(n)


def match_score(sequence: FloatArray, template: FloatArray) -> float:
    """Normalised cross-correlation, maximised over circular shifts (computed with the FFT)."""
    if sequence.shape != template.shape:
        raise ValueError("sequence and template lengths differ")
    corr = np.fft.irfft(np.fft.rfft(sequence) * np.conj(np.fft.rfft(template)), n=len(sequence))
    return float(np.max(corr) / len(sequence))


# A cone's outline is a trapezoid; the narrow end may be this fraction of the wide one and still count
# (a 9 deg cone of 40 mm mid-height radius and 150 mm height: 0.48). Narrower is a wedge, not a package.
MIN_END_WIDTH_RATIO = 0.4


def untapered(contour: NDArray[np.int32] | FloatArray, mask: NDArray[np.uint8]) -> FloatArray | None:
    """The contour (N, 1, 2) of a cell with its sides' taper taken out, or None when it has none to take.

    Issue 6: the template is a cylinder's outline, and a cone's trapezoid scores below it (0.54 at 9 deg),
    so cones would go unfound in a whole frame. The package's sides are fitted as straight lines over the
    middle half of its rows (the end stubs lie outside it); every point is then moved along its row,
    about the centre line, by the ratio of the mid-height width to the width at its row. A cylinder's
    sides are already parallel; it comes back unchanged (None). ``mask``: (h, w) the filled cell, in the
    contour's coordinates.
    """
    rows, left, right = Region((0, 0, mask.shape[1], mask.shape[0]), mask).row_extent()
    if rows.size < 8:
        return None
    middle = (rows >= np.quantile(rows, 0.25)) & (rows <= np.quantile(rows, 0.75))
    (lb, la), (rb, ra) = np.polyfit(rows[middle], left[middle], 1), np.polyfit(rows[middle], right[middle], 1)
    y0, y1 = float(rows[0]), float(rows[-1])

    def width(y: FloatArray | float) -> FloatArray:
        return np.asarray((ra + rb * np.asarray(y)) - (la + lb * np.asarray(y)), float)

    ends = width(np.array([y0, y1]))
    if ends.min() <= 0 or not MIN_END_WIDTH_RATIO <= ends.min() / ends.max() <= 0.98:
        return None  # a wedge, or (nearly) parallel sides: nothing to untaper
    pts = np.asarray(contour, float).reshape(-1, 2)
    y = np.clip(pts[:, 1], y0, y1)
    centre = 0.5 * ((la + lb * y) + (ra + rb * y))
    x = centre + (pts[:, 0] - centre) * width(0.5 * (y0 + y1)) / width(y)
    return np.stack([x, pts[:, 1]], axis=1).reshape(-1, 1, 2)


def ideal_outline(core_width: float = 0.3, stub_height: float = 0.12) -> NDArray[np.int32]:
    """The outline of an idealised bobbin (package with a core stub at each end), as a contour."""
    s = 1000.0
    half_core = core_width / 2
    stub = stub_height
    pts = [
        (0.5 - half_core, 0.0), (0.5 + half_core, 0.0), (0.5 + half_core, stub), (1.0, stub),
        (1.0, 1.0 - stub), (0.5 + half_core, 1.0 - stub), (0.5 + half_core, 1.0), (0.5 - half_core, 1.0),
        (0.5 - half_core, 1.0 - stub), (0.0, 1.0 - stub), (0.0, stub), (0.5 - half_core, stub),
    ]
    return (np.array(pts) * s).astype(np.int32).reshape(-1, 1, 2)


def load_template(path: str | Path | None = None) -> FloatArray:
    """The centroid-distance template: from ``path`` (JSON written by ``save_template``) or the default."""
    try:
        if path is None:
            text = resources.files("app.core.vision").joinpath("data/bobbin_template.json").read_text()
        else:
            text = Path(path).read_text()
        data = json.loads(text)
        seq = np.asarray(data["sequence"], float)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"template {path or '(default)'} is unreadable: {exc}") from exc
    if seq.shape != (SEQUENCE_LENGTH,):
        raise InputError(f"template {path} must hold {SEQUENCE_LENGTH} values, not {seq.size}")
    return seq


def save_template(sequence: FloatArray, path: str | Path, source: str) -> None:
    Path(path).write_text(json.dumps({"source": source, "sequence": [round(float(v), 6) for v in sequence]},
                                     indent=1))


@dataclass(frozen=True)
class Region:
    """A cell of the edge map in full-resolution raw pixels: bounding box and filled mask inside it."""

    bbox: tuple[int, int, int, int]  # x, y, w, h
    # The filled mask (h, w), 255 inside, or how to draw it: a side pair's region is drawn only when first asked
    # for, since of the hundreds of pairs in a right eye's search band a few are measured (issue 11).
    fill: NDArray[np.uint8] | Callable[[], NDArray[np.uint8]]

    @cached_property
    def mask(self) -> NDArray[np.uint8]:
        """(h, w), 255 inside."""
        return self.fill() if callable(self.fill) else self.fill

    def row_extent(self) -> tuple[NDArray[np.int64], FloatArray, FloatArray]:
        """(rows, leftmost x, rightmost x) of the mask, raw image coordinates, rows that hold it."""
        x, y, _, _ = self.bbox
        inside = self.mask > 0
        has = inside.any(axis=1)
        rows = np.nonzero(has)[0]
        left = np.argmax(inside[rows], axis=1).astype(float)
        right = (inside.shape[1] - 1 - np.argmax(inside[rows, ::-1], axis=1)).astype(float)
        return rows + y, left + x, right + x


@dataclass(frozen=True)
class Candidate:
    """One located bobbin: the package cell and its template score. (The core tube is found later, from
    the solved axis: see ``measure``.)"""

    package: Region
    score: float  # a cell: centroid-distance NCC with the template, in [-1, 1]; a side pair: Evidence.score
    outline_px: int | None = None  # how far the outline may be off the silhouette; None: a cell's (edges.SCAN_IN_PX)
    # A side pair: the score of the outline handed over (``side_pairs._outline_evidence``: its sides on its own rows,
    # its ends), which the reading reports; and where the localiser saw no core stub, the same with a core tube on its
    # axis, which the measurement's core tube stage may find (``bobbin.measure_candidate``). None: ``score`` is it.
    outline_score: float | None = None
    cored_score: float | None = None

    @property
    def bbox(self) -> tuple[int, int, int, int]:
        return self.package.bbox


def _gauss_kernels(sigma: float, radius: int) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """(Gaussian, derivative of Gaussian) 1-D kernels of the given sigma, as columns for sepFilter2D."""
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    g = np.exp(-0.5 * (x / sigma) ** 2)
    g /= g.sum()
    dg = -x / sigma**2 * g  # d/dx of the normalised Gaussian; correlation order for cv2 (x increases right)
    return g.astype(np.float32).reshape(-1, 1), (-dg).astype(np.float32).reshape(-1, 1)


@dataclass(frozen=True)
class _Scale:
    """Everything that depends on the size the cells are computed at; lengths in work-scale pixels."""

    scale: float
    step_kernel: NDArray[np.float32]
    smooth_kernel: NDArray[np.float32]
    edge_grow: int  # edges are thickened by this much so that small gaps close
    neck: int  # a cell joined to another through a neck narrower than twice this is split there

    @classmethod
    def at(cls, scale: float) -> _Scale:
        def px(full_res_px: float) -> int:
            return max(1, round(full_res_px * scale))

        fine, coarse = 2.0 * scale, 8.0 * scale  # 2 and 8 full-resolution pixels
        radius = int(np.ceil(3 * coarse))
        g_coarse, dg_coarse = _gauss_kernels(coarse, radius)
        _, dg_fine = _gauss_kernels(fine, radius)
        grow = px(6)
        # The step kernel is scaled by 8 to the units of a 3x3 Sobel, in which the Canny thresholds below are given.
        return cls(scale, 8.0 * (dg_fine - dg_coarse), g_coarse, grow, px(14))

    def px(self, full_res_px: float) -> int:
        return max(1, round(full_res_px * self.scale))


SEARCH = _Scale.at(WORK_SCALE)


def _step_gradients(image: NDArray[np.float32], sc: _Scale) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """(dx, dy) (H, W[, C]) that respond to long, sharp steps and not to texture or shading.

    Each derivative is taken across the edge at a fine scale (sigma 1) and smoothed along it at a coarse
    one (sigma 4: the cross-wound texture averages out along a silhouette), minus the derivative at the
    coarse scale across: a linear ramp, like the shading of a limb, has the same slope at both scales and
    cancels; a step does not. Both terms share the along-edge smoothing, so each derivative is one
    separable filter.
    """
    dx = cv2.sepFilter2D(image, cv2.CV_32F, sc.step_kernel, sc.smooth_kernel)
    dy = cv2.sepFilter2D(image, cv2.CV_32F, sc.smooth_kernel, sc.step_kernel)
    return dx, dy


# Canny hysteresis thresholds on the step gradients (Sobel units: about 8x grey levels per pixel).
CANNY_LOW, CANNY_HIGH = 12.0, 30.0
STRONG_LOW, STRONG_HIGH = 60.0, 120.0  # isotropic Canny for strong curved outlines


def _cells(bgr: NDArray[np.uint8], sc: _Scale = SEARCH) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """Label image of the edge-map cells at work scale, and their stats (cv2 connectedComponents)."""
    small = cv2.resize(bgr, None, fx=sc.scale, fy=sc.scale, interpolation=cv2.INTER_AREA)
    # Per pixel, the colour channel with the strongest step: a silhouette weak in grey may be strong in
    # one channel.
    dx, dy = _step_gradients(small.astype(np.float32), sc)
    if dx.ndim == 3:
        best = np.argmax(dx * dx + dy * dy, axis=2)[..., None]
        dx = np.take_along_axis(dx, best, axis=2)[..., 0]
        dy = np.take_along_axis(dy, best, axis=2)[..., 0]
    edges = cv2.Canny(np.clip(dx, -32767, 32767).astype(np.int16), np.clip(dy, -32767, 32767).astype(np.int16),
                      CANNY_LOW, CANNY_HIGH, L2gradient=True)
    # Curved, high-contrast outlines (the end faces' arcs) are blurred by the anisotropic filters; an
    # isotropic Canny with thresholds far above texture and shading keeps them closed.
    grey = cv2.cvtColor(small, cv2.COLOR_BGR2GRAY) if small.ndim == 3 else small
    edges |= cv2.Canny(cv2.GaussianBlur(grey, (0, 0), 3.0 * sc.scale), STRONG_LOW, STRONG_HIGH, L2gradient=True)
    # Thicken the edges so that gaps of a few pixels close (silhouettes fade where a side turns into an
    # end face). Cells shrink by the same amount; ``_region`` grows them back.
    edges = cv2.dilate(edges, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * sc.edge_grow + 1,) * 2))
    _, labels, stats, _ = cv2.connectedComponentsWithStats((edges == 0).astype(np.uint8), connectivity=4)
    return _split_leaks(labels, stats, sc)


def _split_leaks(labels: NDArray[np.int32], stats: NDArray[np.int32], sc: _Scale
                 ) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """Split large non-convex cells at narrow necks and add the parts as new cells.

    Where a silhouette fades over a few pixels (a dark limb's shoulder against a dark wall) the package
    cell leaks into the background through a narrow gap; an opening cuts such necks, and the package
    comes out as a part of its own. The original cell stays too, so nothing that was whole is lost.
    """
    # A cell joined to another through a neck narrower than 2 x sc.neck is split there.
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * sc.neck + 1,) * 2)
    extra_stats = []
    out = labels
    next_label = len(stats)
    for i in range(1, len(stats)):
        x, y, w, h, area = (int(v) for v in stats[i])
        whole = w == labels.shape[1] and h == labels.shape[0]  # the background around everything
        if h < sc.px(80) or w < sc.px(20) or (area > 0.9 * w * h and not whole):
            continue  # small, or already box-like: nothing to split
        cell = (labels[y:y + h, x:x + w] == i).astype(np.uint8)
        opened = cv2.morphologyEx(cell, cv2.MORPH_OPEN, kernel)
        n, sub, sub_stats, _ = cv2.connectedComponentsWithStats(opened, connectivity=4)
        if n <= 2:
            continue  # no neck cut: the opening left one piece (or none)
        if out is labels:
            out = labels.copy()
        for k in range(1, n):
            sx, sy, sw, sh, sa = (int(v) for v in sub_stats[k])
            if sh < sc.px(80) or sw < sc.px(20):
                continue
            part = out[y:y + h, x:x + w]
            part[sub == k] = next_label
            extra_stats.append([sx + x, sy + y, sw, sh, sa])
            next_label += 1
    if not extra_stats:
        return labels, stats
    return out, np.vstack([stats, np.asarray(extra_stats, stats.dtype)])


def _region(labels: NDArray[np.int32], stats: NDArray[np.int32], i: int, offset: tuple[int, int],
            sc: _Scale = SEARCH) -> Region:
    x, y, w, h = (int(v) for v in stats[i, :4])
    small = (labels[y:y + h, x:x + w] == i).astype(np.uint8) * 255
    # Back to full resolution; the edge dilation shrank the cell, so grow it back by as much.
    g = sc.edge_grow
    small = cv2.copyMakeBorder(small, g, g, g, g, cv2.BORDER_CONSTANT, value=0)
    small = cv2.dilate(small, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * g + 1,) * 2))
    x, y = x - g, y - g
    full = cv2.resize(small, None, fx=1 / sc.scale, fy=1 / sc.scale, interpolation=cv2.INTER_NEAREST)
    s = 1 / sc.scale
    fx, fy = int(x * s), int(y * s)
    # Crop what the growth pushed past the image border.
    H, W = int(labels.shape[0] * s), int(labels.shape[1] * s)
    x0, y0 = max(fx, 0), max(fy, 0)
    x1, y1 = min(fx + full.shape[1], W), min(fy + full.shape[0], H)
    full = full[y0 - fy:y1 - fy, x0 - fx:x1 - fx]
    return Region((x0 + offset[0], y0 + offset[1], full.shape[1], full.shape[0]), full)


def locate_bobbins(image: NDArray[np.uint8], template: FloatArray, roi: Roi | None = None,
                   min_height_px: int = 80, min_score: float = 0.0) -> list[Candidate]:
    """Every bobbin-like cell in the image (or inside ``roi``), best template score first.

    ``image``: (H, W, 3) BGR or (H, W) grey raw image. Coordinates in the result are full-resolution
    raw pixels of the whole image.
    """
    offset = (0, 0)
    if roi is not None:
        roi.check_inside(image.shape[1], image.shape[0])
        image = image[roi.y:roi.y + roi.h, roi.x:roi.x + roi.w]
        offset = (roi.x, roi.y)
    labels, stats = _cells(image)
    found = []
    w_all, h_all, a_all = (stats[:, k].astype(np.int64) for k in (2, 3, 4))
    big = ((h_all / WORK_SCALE >= min_height_px) & (w_all / WORK_SCALE >= min_height_px / 4)
           & (a_all >= 0.6 * w_all * h_all))
    # Not the background cell that surrounds everything.
    big &= ~((w_all == labels.shape[1]) & (h_all == labels.shape[0]))
    big[0] = False
    for i in (int(v) for v in np.flatnonzero(big)):
        x, y, w, h, area = (int(v) for v in stats[i])
        cell = (labels[y:y + h, x:x + w] == i).astype(np.uint8)
        contours, _ = cv2.findContours(cell, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        hull = cv2.convexHull(max(contours, key=cv2.contourArea))
        if area < 0.7 * cv2.contourArea(hull):
            continue  # bobbins are convex; the gaps between cables are not
        score = match_score(centroid_distance_sequence(hull), template)
        straight = untapered(hull, cell)
        if straight is not None:  # a cone: scored as the cylinder it would be with parallel sides
            score = max(score, match_score(centroid_distance_sequence(straight), template))
        if score < min_score:
            continue
        found.append(Candidate(package=_region(labels, stats, i, offset), score=score))
    found.sort(key=lambda cand: -cand.score)
    return found


def template_from_image(image: NDArray[np.uint8], roi: Roi | None = None) -> FloatArray:
    """Build a template from a reference image of one bobbin: the hull sequence of its largest
    convex cell (inside ``roi`` if given)."""
    flat = np.zeros(SEQUENCE_LENGTH)
    flat[0] = 1.0  # a neutral template: every convex cell scores alike, the largest wins below
    cands = locate_bobbins(image, (flat - flat.mean()) / flat.std(), roi=roi, min_score=-1.0)
    if not cands:
        raise InputError("no bobbin-like outline found in the reference image")
    best = max(cands, key=lambda c: c.package.bbox[2] * c.package.bbox[3])
    contours, _ = cv2.findContours(best.package.mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return centroid_distance_sequence(cv2.convexHull(max(contours, key=cv2.contourArea)))
