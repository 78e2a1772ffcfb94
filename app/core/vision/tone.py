"""The camera's tone curve: what turns linear light into the levels an image holds (issue 10).

Optics blur a silhouette in linear light; the camera then applies its tone curve (UVC webcams and JPEG:
sRGB, IEC 61966-2-1), which moves a blurred step's half-way level towards the darker side by 0.3-0.5 px
at the contrasts of a bobbin against a wall. The edge model therefore finds an edge's centre in linear
light. A renderer that writes linear values as levels (the project's own did, until issue 10) hides this.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def _inverse_curve(levels: FloatArray) -> FloatArray:
    c = np.clip(np.asarray(levels, float) / 255.0, 0.0, 1.0)
    return np.asarray(np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4), np.float64)


_LINEAR_OF_LEVEL = _inverse_curve(np.arange(256.0))  # the curve at every whole level: the same values, bit for bit


def linear_light(levels: FloatArray) -> FloatArray:
    """Camera levels (0-255, sRGB-encoded) to linear light (0-1): the inverse sRGB transfer curve.

    An image's own samples are whole levels: those are looked up in the curve's table (the power costs 20 ns a
    value, and the blind plane of one side converts 40,000-120,000 of them; issue 11); anything else (row means,
    interpolated values) is computed."""
    a = np.asarray(levels, float)
    whole = a.astype(np.int64)
    if a.size >= 64 and np.array_equal(whole, a) and whole.min() >= 0 and whole.max() <= 255:
        return _LINEAR_OF_LEVEL[whole]
    return _inverse_curve(a)


def srgb_levels(linear: FloatArray) -> FloatArray:
    """Linear light (0-1) to sRGB-encoded levels (0-255): the transfer curve of IEC 61966-2-1."""
    c = np.clip(np.asarray(linear, float), 0.0, 1.0)
    return np.asarray(255.0 * np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055), np.float64)
