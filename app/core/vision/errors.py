"""Errors the measurement core raises for unusable input; the shells turn them into exit codes or 4xx."""


class VisionError(Exception):
    """Base class: the input cannot give a measurement. The message says why, for a person."""


class InputError(VisionError):
    """The images themselves are unusable (unreadable, corrupt, mismatched, ROI outside the image)."""


class CalibrationError(VisionError):
    """The calibration file or data is missing, malformed or inconsistent."""


class NoBobbinError(VisionError):
    """No bobbin could be located or measured in the images."""


class MethodError(NoBobbinError):
    """A bobbin was found, but the chosen method cannot measure it (SGBM with the core hidden). In a whole
    frame such a bobbin is reported as unmeasured, never silently dropped."""
