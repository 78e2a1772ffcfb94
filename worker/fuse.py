"""Pure fusion of one spindle's per-frame measurements at a station into the one reading sent.

The frames of a stop see the same bobbin; they differ by sensor noise, MJPEG and the odd bad frame (a
passing hand, a glitch). The fused radius is the median of the frames that agree with it (within
3 x 1.4826 MAD, at least ``max_spread_mm / 2``). Its uncertainty stays at the single-frame value (or
the observed spread, if larger) rather than shrinking by sqrt(n): most of the single-frame budget
is calibration and edge bias, which all frames of one stop share.

The shape is the one most kept frames saw (``unknown`` and ``shape_inconsistent`` when none has a
majority); half-angle, radius profile and volume are medians over the frames of that shape.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass

from app.contract import Reading
from app.core.vision.measure import BobbinMeasurement
from app.core.vocabulary import Flag, Shape


@dataclass(frozen=True)
class Fused:
    """The one reading of a spindle at a station (under the contract, ``app.contract.Reading``), and how the
    frames agreed on it."""

    reading: Reading
    frames_used: int
    frames_total: int
    spread_mm: float  # max - min of the frames kept


def fuse(readings: list[BobbinMeasurement], frames_total: int, min_frames: int,
         max_spread_mm: float) -> Fused | None:
    """The fused reading, or None when fewer than ``min_frames`` frames measured the spindle.

    Flags: every flag raised in at least half the frames kept; ``frames_disagree`` when the kept frames
    spread wider than ``max_spread_mm`` or more than a third were rejected as outliers.
    Raises ``pydantic.ValidationError`` when the fused values break the contract's bounds.
    """
    if len(readings) < min_frames:
        return None
    radii = [r.radius_mm for r in readings]
    centre = statistics.median(radii)
    mad = statistics.median(abs(x - centre) for x in radii)
    window = max(3 * 1.4826 * mad, max_spread_mm / 2)
    kept = [r for r in readings if abs(r.radius_mm - centre) <= window]
    radius = statistics.median(r.radius_mm for r in kept)
    spread = max(r.radius_mm for r in kept) - min(r.radius_mm for r in kept)
    single = statistics.median(r.uncertainty_mm for r in kept)
    robust_sd = 1.4826 * statistics.median(abs(r.radius_mm - radius) for r in kept)
    counts: dict[str, int] = {}
    for r in kept:
        for f in set(r.flags):
            counts[f] = counts.get(f, 0) + 1
    flags = sorted(f for f, n in counts.items() if 2 * n >= len(kept))
    if spread > max_spread_mm or 3 * (len(readings) - len(kept)) > len(readings):
        flags.append(Flag.FRAMES_DISAGREE)
    if len(kept) < min_frames and Flag.FRAMES_DISAGREE not in flags:
        flags.append(Flag.FRAMES_DISAGREE)
    shapes = [r.shape for r in kept]
    shape = max(set(shapes), key=shapes.count)
    if 2 * shapes.count(shape) <= len(shapes):
        shape = Shape.UNKNOWN
    if shape == Shape.UNKNOWN and Flag.SHAPE_INCONSISTENT not in flags:
        flags = sorted([*flags, Flag.SHAPE_INCONSISTENT])
    same = [r for r in kept if r.shape == shape]
    angles = [r.half_angle_deg for r in same if r.half_angle_deg is not None]
    profiles = [r.radius_profile_mm for r in same if r.radius_profile_mm is not None]
    volumes = [r.yarn_volume_cm3 for r in same if r.yarn_volume_cm3 is not None]
    cores = [r.core_radius_mm for r in kept if r.core_radius_mm is not None]
    sources = [r.core_source for r in kept if r.core_source is not None]
    core = statistics.median(cores) if cores else None
    reading = Reading.model_validate({  # the core's words and dicts, checked into the contract's types
        "radius_mm": radius,
        "uncertainty_mm": max(single, robust_sd),
        "core_radius_mm": core,
        "core_source": statistics.mode(sources) if sources else None,
        "margin_mm": None if core is None else radius - core,
        "distance_mm": statistics.median(r.distance_mm for r in kept),
        "flags": flags, "shape": shape,
        "half_angle_deg": statistics.median(angles) if angles else None,
        "radius_profile_mm": {k: statistics.median(p[k] for p in profiles) for k in profiles[0]} if profiles else None,
        "yarn_volume_cm3": statistics.median(volumes) if volumes else None,
    })
    return Fused(reading, frames_used=len(kept), frames_total=frames_total, spread_mm=spread)
