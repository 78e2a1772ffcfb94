"""Pure checks on captured frames: is this frame worth measuring?

A USB camera after a glitch, or a damaged recording, gives frames that decode to nothing, to the wrong
size, to one flat colour, or with a flat grey tail where a truncated MJPEG frame ran out of data. After
an unplug, OpenCV may also keep returning the last frame as a success: a frame bit-identical to the
previous one is *frozen* (a live sensor never repeats its noise exactly).
"""

from __future__ import annotations

import hashlib

import numpy as np
from numpy.typing import NDArray

TAIL_ROWS = 16  # a truncated MJPEG frame is filled with one grey level below the last decoded block row
FLAT_STD = 0.5  # grey levels: less spread than this over a whole frame or tail is no picture


def digest(frame: NDArray[np.uint8]) -> bytes:
    """A fingerprint of the whole frame for the frozen-frame check (exact: any changed pixel changes it)."""
    return hashlib.blake2b(np.ascontiguousarray(frame).data, digest_size=16).digest()


def frame_problem(frame: NDArray[np.uint8] | None, width: int, height: int,
                  previous_digest: bytes | None = None) -> tuple[str | None, bytes | None]:
    """(problem or None, this frame's digest). A problem reads "<reason>: <detail>", the reason one of
    'empty', 'wrong size', 'wrong pixel type', 'flat', 'truncated', 'frozen' (the heartbeat counts by it)."""
    if frame is None or frame.size == 0:
        return "empty: the frame did not decode", None
    if frame.ndim not in (2, 3) or frame.shape[0] != height or frame.shape[1] != width:
        return f"wrong size: {frame.shape[1]}x{frame.shape[0]}, expected {width}x{height}", None
    if frame.dtype != np.uint8:
        return f"wrong pixel type: {frame.dtype}, expected uint8", None
    sample = frame[::8, ::8]
    if float(sample.std()) < FLAT_STD:
        return "flat: one colour over the whole frame (lens cap, dead sensor or broken stream)", None
    tail = frame[-TAIL_ROWS:]
    if float(tail.std()) < FLAT_STD and float(frame[:-TAIL_ROWS:8, ::8].std()) >= FLAT_STD:
        return "truncated: the bottom rows are one flat colour (incomplete MJPEG frame)", None
    d = digest(frame)
    if previous_digest is not None and d == previous_digest:
        return "frozen: identical to the previous frame", d
    return None, d
