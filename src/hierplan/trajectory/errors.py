"""Errors of :mod:`hierplan.trajectory`."""

from __future__ import annotations

from hierplan.errors import HierplanError

__all__ = ["PlanInputError", "SplineError", "TrajectoryError"]


class TrajectoryError(HierplanError):
    """Base class of the mid-level planner's errors."""


class SplineError(TrajectoryError):
    """A B-spline was specified with impossible parameters (degree, pieces, smoothness, horizon)."""


class PlanInputError(TrajectoryError):
    """The planner received unusable input: no feasible sets, NaN pose, a start outside the sets,
    non-positive horizon or period, etc. The message names the fault."""
