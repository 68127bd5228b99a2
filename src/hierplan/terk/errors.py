"""Errors of the TeRK/Qwerk layer (:mod:`hierplan.terk`)."""

from __future__ import annotations

from hierplan.errors import HierplanError

__all__ = ["TerkCommandError", "TerkConfigError", "TerkConnectionError", "TerkError"]


class TerkError(HierplanError):
    """Base class of every error raised by :mod:`hierplan.terk`."""


class TerkConfigError(TerkError):
    """A drive or endpoint parameter is out of range (the message names it and the value)."""


class TerkCommandError(TerkError):
    """A motor command is malformed: wrong sequence lengths, unknown mode, out-of-range value."""


class TerkConnectionError(TerkError):
    """The Qwerk motor service could not be reached or did not answer in time."""
