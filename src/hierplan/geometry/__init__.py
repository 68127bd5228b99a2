"""Planar geometry: convex polygons in vertex and half-plane form; simple polygons and their
convex pieces."""

from __future__ import annotations

from hierplan.geometry.errors import GeometryError, PolygonError
from hierplan.geometry.polygon import (
    ConvexPolygon,
    clip_halfplane,
    halfplanes,
    is_convex,
    signed_area,
)
from hierplan.geometry.simple import CONVEX_TOLERANCE, SimplePolygon, convex_pieces

__all__ = [
    "CONVEX_TOLERANCE",
    "ConvexPolygon",
    "GeometryError",
    "PolygonError",
    "SimplePolygon",
    "clip_halfplane",
    "convex_pieces",
    "halfplanes",
    "is_convex",
    "signed_area",
]
