"""Errors of :mod:`hierplan.geometry`."""

from __future__ import annotations

from hierplan.errors import HierplanError

__all__ = ["GeometryError", "PolygonError"]


class GeometryError(HierplanError):
    """A geometric computation received input it cannot work with."""


class PolygonError(GeometryError):
    """A polygon is malformed: too few vertices, NaN, degenerate, self-intersecting, or
    non-convex where a convex one is needed."""
