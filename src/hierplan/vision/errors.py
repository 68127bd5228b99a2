"""Errors of :mod:`hierplan.vision`."""

from __future__ import annotations

from hierplan.errors import HierplanError

__all__ = ["CalibrationError", "ImageError", "VisionError"]


class VisionError(HierplanError):
    """The vision pipeline received input it cannot work with."""


class CalibrationError(VisionError):
    """A calibration file or correspondence set is missing, malformed or degenerate."""


class ImageError(VisionError):
    """An image is unreadable, empty, of the wrong type/encoding or of the wrong size."""
