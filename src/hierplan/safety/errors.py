"""Errors of the safety filter (:mod:`hierplan.safety`)."""

from __future__ import annotations

from hierplan.errors import HierplanError

__all__ = ["SafetyConfigError", "SafetyError"]


class SafetyError(HierplanError):
    """Base class of every error raised by :mod:`hierplan.safety`."""


class SafetyConfigError(SafetyError):
    """A filter setting is out of range (the message names it and the value)."""
