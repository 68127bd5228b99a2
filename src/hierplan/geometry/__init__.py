"""Planar geometry: convex polygons in vertex and half-plane form."""

from __future__ import annotations

from hierplan.geometry.errors import GeometryError, PolygonError
from hierplan.geometry.polygon import (
    ConvexPolygon,
    clip_halfplane,
    halfplanes,
    is_convex,
    signed_area,
)

__all__ = [
    "ConvexPolygon",
    "GeometryError",
    "PolygonError",
    "clip_halfplane",
    "halfplanes",
    "is_convex",
    "signed_area",
]
