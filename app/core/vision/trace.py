"""What one measurement saw, stage by stage (issue 10: "see what it sees").

The pipeline records into a ``Trace`` when it is given one (``measure_rois(..., trace=t)``): the boxes it
searched, every candidate outline with its score and what became of it, the edge points and fitted lines
of each silhouette side, the solved axis, the core stubs, and the result or the reason for failure.
``app.core.vision.draw`` turns a trace into a picture; the CLI's ``measure --debug DIR`` writes it, and the
service can return the same picture. Recording costs nothing when no trace is passed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Box = tuple[int, int, int, int]


@dataclass(frozen=True)
class BoxMark:
    eye: str  # "left" or "right"
    box: Box  # x, y, w, h in raw pixels
    label: str
    kind: str  # "roi", "band", "candidate", "chosen", "rejected"


@dataclass(frozen=True)
class PointsMark:
    eye: str
    x: FloatArray
    y: FloatArray
    kind: str  # "edge" (package silhouette points), "core" (core stub points)


@dataclass(frozen=True)
class LineMark:
    eye: str
    x: FloatArray  # raw-image polyline
    y: FloatArray
    label: str
    kind: str  # "side", "axis", "core"


@dataclass
class Trace:
    """Marks for both eyes, and lines of text: each stage's decision in words."""

    boxes: list[BoxMark] = field(default_factory=list)
    points: list[PointsMark] = field(default_factory=list)
    lines: list[LineMark] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def box(self, eye: str, box: Box, label: str, kind: str) -> None:
        self.boxes.append(BoxMark(eye, tuple(int(v) for v in box), label, kind))  # type: ignore[arg-type]

    def edge_points(self, eye: str, x: FloatArray, y: FloatArray, kind: str = "edge") -> None:
        self.points.append(PointsMark(eye, np.asarray(x, float), np.asarray(y, float), kind))

    def line(self, eye: str, x: FloatArray, y: FloatArray, label: str, kind: str) -> None:
        self.lines.append(LineMark(eye, np.asarray(x, float), np.asarray(y, float), label, kind))

    def note(self, text: str) -> None:
        self.notes.append(text)

    @classmethod
    def merged(cls, traces: list[Trace]) -> Trace:
        """One trace with the marks and notes of all (a frame measured in several ROIs: one picture)."""
        return cls([b for t in traces for b in t.boxes], [p for t in traces for p in t.points],
                   [ln for t in traces for ln in t.lines], [n for t in traces for n in t.notes])
