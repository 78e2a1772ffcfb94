"""The project's one vocabulary (issue 15): every status, shape, flag, state and method, declared once.

Pure: the measurement core, the forecast, the worker and the API schemas all use these, so a misspelled flag
is an ``AttributeError`` at import, not a reading that silently skips outlier rejection. Each is a
``StrEnum``: its members are the strings the API and the database carry (``Flag.LOW_MATCH_SCORE ==
"low_match_score"``), so stored data and the wire format stay exactly as they were.
"""

from __future__ import annotations

from enum import StrEnum


class Status(StrEnum):
    """A spindle's status for the MES and the operators (``app.core.yarn.status_of``), most urgent first."""

    EMPTY = "empty"
    CRITICAL = "critical"
    LOW = "low"
    STALE = "stale"
    UNKNOWN = "unknown"
    OK = "ok"


class Shape(StrEnum):
    """A measured package's shape (``app.core.vision.shape``); a layout's bobbin type is a cylinder or a cone."""

    CYLINDER = "cylinder"
    CONE = "cone"
    UNKNOWN = "unknown"


class Flag(StrEnum):
    """Why a reading deserves doubt. Raised by the measurement core, the worker's fusion and the store; the
    forecast weighs the ``DISTRUSTED`` ones less. A client may send only these (422 otherwise)."""

    CORE_NOT_VISIBLE = "core_not_visible"  # the core radius is the bobbin type's, not measured
    OUTSIDE_WORKING_RANGE = "outside_working_range"  # the axis is nearer or farther than the camera is made for
    NEAR_IMAGE_BORDER = "near_image_border"  # a silhouette side within a few pixels of the frame's edge
    LOW_MATCH_SCORE = "low_match_score"  # the outline is a poor match for a bobbin
    SHAPE_INCONSISTENT = "shape_inconsistent"  # the sides bend, or the package's shape could not be told
    LEFT_RIGHT_DISAGREE = "left_right_disagree"  # the two eyes' outlines do not describe one package
    PARTIAL_OCCLUSION = "partial_occlusion"  # something stands in front of part of the package
    FRAMES_DISAGREE = "frames_disagree"  # the worker's frames of one station gave different radii
    SHAPE_MISMATCH = "shape_mismatch"  # a cone where the layout says cylinder, or the reverse


# Readings whose geometry does not hold together: the two eyes' outlines are not one package, or the outline is no
# clean cylinder or cone. Such a reading is more often of the wrong outline than of a damaged package.
UNSOUND = frozenset({Flag.SHAPE_INCONSISTENT, Flag.LEFT_RIGHT_DISAGREE})

# Readings used with a larger noise by the run-out model (app.core.forecast): they say roughly where the package
# is, but not well enough to move the rate.
DISTRUSTED = frozenset({Flag.LEFT_RIGHT_DISAGREE, Flag.SHAPE_INCONSISTENT, Flag.LOW_MATCH_SCORE,
                        Flag.PARTIAL_OCCLUSION, Flag.FRAMES_DISAGREE})


class PredictionState(StrEnum):
    """What the run-out model can say of a spindle (``app.core.forecast.forecast``)."""

    CONSUMING = "consuming"
    STOPPED = "stopped"
    NEW_BOBBIN = "new_bobbin"
    INSUFFICIENT_DATA = "insufficient_data"


class MachineRun(StrEnum):
    """A loom's own state as the MES reports it (``PUT /machines/{id}/state``)."""

    RUNNING = "running"
    STOPPED = "stopped"


class CameraState(StrEnum):
    """A capture worker's camera (``worker.capture``), as its heartbeat reports it."""

    STARTING = "starting"
    RUNNING = "running"
    STALLED = "stalled"  # no good frame for the watchdog's limit: frozen, hung or dead
    FAILED = "failed"  # cannot be opened or read
    ENDED = "ended"  # a replay or a finite source ran out
    STOPPED = "stopped"


class Method(StrEnum):
    """How a radius was measured: the paper's geometric method, or one of the baselines."""

    GEOMETRIC = "geometric"
    LSQ = "lsq"
    MONOCULAR = "monocular"
    SGBM = "sgbm"


class Source(StrEnum):
    """Where a reading came from: the patrol robot, or an ad-hoc upload."""

    PATROL = "patrol"
    ADHOC = "adhoc"


class CoreSource(StrEnum):
    """Where a reading's core radius came from."""

    MEASURED = "measured"
    GIVEN = "given"
