"""The picture of a ``Trace``: both eyes side by side, with what each stage saw drawn on them.

Colours (BGR): the ROI and the right eye's search band grey-white; candidate outlines yellow, the one
measured green, those that failed red (each with its score); silhouette edge points cyan, fitted sides
magenta; the solved axis blue; core stub points orange. The trace's notes are printed across the top:
the result with its uncertainty and flags, or which stage failed and the number that decided it.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from app.core.vision.trace import Trace

COLOURS = {
    "roi": (230, 230, 230), "band": (180, 180, 180), "candidate": (0, 220, 255), "chosen": (0, 200, 0),
    "rejected": (0, 0, 255), "edge": (255, 255, 0), "core": (0, 140, 255), "side": (255, 0, 255),
    "axis": (255, 80, 0),
}
NOTE_HEIGHT_PX = 26


def render(trace: Trace, left: NDArray[np.uint8], right: NDArray[np.uint8], scale: float = 0.5) -> NDArray[np.uint8]:
    """(H', W', 3) BGR picture: the two raw eyes side by side at ``scale``, marks drawn, notes on top."""
    eyes = {"left": _bgr(left), "right": _bgr(right)}
    for name, image in eyes.items():
        for b in (m for m in trace.boxes if m.eye == name):
            x, y, w, h = b.box
            thick = 3 if b.kind == "chosen" else 2
            cv2.rectangle(image, (x, y), (x + w, y + h), COLOURS[b.kind], thick)
            if b.label:
                cv2.putText(image, b.label, (x + 4, max(y - 8, 20)), cv2.FONT_HERSHEY_SIMPLEX, 0.9,
                            COLOURS[b.kind], 2, cv2.LINE_AA)
        for p in (m for m in trace.points if m.eye == name):
            for x, y in zip(np.round(p.x).astype(int), np.round(p.y).astype(int), strict=True):
                cv2.circle(image, (int(x), int(y)), 1, COLOURS[p.kind], -1)
        for line in (m for m in trace.lines if m.eye == name):
            pts = np.round(np.column_stack([line.x, line.y])).astype(np.int32).reshape(-1, 1, 2)
            cv2.polylines(image, [pts], False, COLOURS[line.kind], 2, cv2.LINE_AA)
    both = np.hstack([eyes["left"], eyes["right"]])
    both = cv2.resize(both, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    header = np.full((NOTE_HEIGHT_PX * max(len(trace.notes), 1) + 8, both.shape[1], 3), 24, np.uint8)
    for i, text in enumerate(trace.notes):
        cv2.putText(header, text[:220], (8, NOTE_HEIGHT_PX * (i + 1)), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                    (240, 240, 240), 1, cv2.LINE_AA)
    return np.vstack([header, both])


def encode_jpeg(picture: NDArray[np.uint8], max_bytes: int) -> tuple[bytes, int, int]:
    """The picture as JPEG bytes of at most ``max_bytes``, with its (width, height).

    Quality goes down first (90, 75, 60: thin coloured lines stay readable to 60), then the size by
    halves: a picture that says what was measured is worth more than a sharp one that is too big to keep.
    Raises ``ValueError`` when even a 1/16 scale at quality 60 does not fit (``max_bytes`` absurdly small)."""
    image = picture
    for _ in range(5):
        for quality in (90, 75, 60):
            ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
            if ok and buf.size <= max_bytes:
                return buf.tobytes(), int(image.shape[1]), int(image.shape[0])
        image = cv2.resize(image, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
    raise ValueError(f"the picture does not fit in {max_bytes} bytes even at 1/16 scale")


def _bgr(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image.copy()
