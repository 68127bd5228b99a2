"""Errors of :mod:`hierplan.faults` (fault injection and fault measurements)."""

from __future__ import annotations

from hierplan.errors import HierplanError

__all__ = ["FaultError"]


class FaultError(HierplanError, ValueError):
    """An invalid fault setting (e.g. a drop rate outside [0, 1))."""
