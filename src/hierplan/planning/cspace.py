"""The configuration space of a disc robot among convex polygonal obstacles (paper Sec. III.A.1).

The robot is a disc of radius ``r`` (m), so its C-space obstacle for any heading is the
Minkowski sum ``O + D(r)`` of the obstacle with the disc. That sum has circular arcs; we replace
the disc by the regular ``n``-gon *circumscribed* about it (its edges are tangent to the circle,
its vertices at ``r / cos(pi / n)``), so ``O + D(r)`` is always contained in the polygon
``O + D_n`` we use: the approximation errs only on the safe side, by at most
``r (1 / cos(pi / n) - 1)``. ``n`` is the smallest value meeting the requested tolerance.

The Minkowski sum of two convex polygons is computed exactly by merging their edge sequences by
angle, vectorised over all obstacles at once with numpy.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from hierplan.geometry import ConvexPolygon
from hierplan.planning import native
from hierplan.planning.errors import CSpaceError

__all__ = [
    "DEFAULT_TOLERANCE",
    "CSpace",
    "build_cspace",
    "circumscribed_polygon",
    "grow_obstacles",
    "segments_for_tolerance",
]

FloatArray = NDArray[np.float64]

#: Default bound (m) on how far the polygonal grown obstacle may extend beyond the exact one.
DEFAULT_TOLERANCE = 0.005

#: Relative safety factor on the circumscribed radius against round-off (keeps "outer" true).
_SAFETY = 1.0 + 1e-9

#: The overlays (union, difference) snap-round to this grid (m), so that near-coincident
#: vertices (two obstacles sharing a corner) become one instead of leaving slivers that would
#: break the triangulation.
GRID = 1e-9

#: Absolute margin (m) added to the circumscribed radius: covers the snapping above, so the
#: snapped grown obstacles still contain the exact ones.
_MARGIN = 1e-8


def segments_for_tolerance(radius: float, tolerance: float) -> int:
    """Smallest ``n >= 6`` with ``radius * (1 / cos(pi / n) - 1) <= tolerance``.

    Raises:
        CSpaceError: ``radius`` is negative or not finite, or ``tolerance`` is not positive.
    """
    if not (math.isfinite(radius) and radius >= 0):
        raise CSpaceError(f"robot radius must be finite and >= 0, got {radius}")
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise CSpaceError(f"approximation tolerance must be finite and > 0 m, got {tolerance}")
    n = 6
    while radius * (1.0 / math.cos(math.pi / n) - 1.0) > tolerance and n < 1024:
        n += 2
    return n


def circumscribed_polygon(radius: float, segments: int) -> FloatArray:
    """Vertices (ccw, m) of the regular ``segments``-gon whose edges are tangent to the circle.

    The polygon contains the closed disc of ``radius`` about the origin.
    """
    k = np.arange(segments, dtype=np.float64)
    # Vertices between the tangent directions; the edge midpoints touch the circle.
    ang = (k + 0.5) * (2.0 * np.pi / segments)
    rv = radius / math.cos(math.pi / segments) * _SAFETY + _MARGIN
    return np.column_stack([rv * np.cos(ang), rv * np.sin(ang)])


def _edge_sort_key(e: FloatArray) -> FloatArray:
    """Angle of edge vectors in [0, 2 pi), zero-length edges sorted last (they add nothing)."""
    a = np.mod(np.arctan2(e[..., 1], e[..., 0]), 2.0 * np.pi)
    zero = np.hypot(e[..., 0], e[..., 1]) == 0.0
    return np.where(zero, 10.0, a)


def _lowest(v: FloatArray, valid: NDArray[np.bool_]) -> NDArray[np.intp]:
    """Index per row of the lowest vertex (ties: leftmost) among the valid ones."""
    # The edge of smallest angle in [0, 2 pi) leaves the lowest-leftmost vertex of a ccw loop.
    y = np.where(valid, v[..., 1], np.inf)
    x = np.where(valid, v[..., 0], np.inf)
    ymin = y.min(axis=1, keepdims=True)
    x = np.where(y <= ymin, x, np.inf)
    return np.asarray(np.argmin(x, axis=1))


def grow_obstacles(
    obstacles: Sequence[ConvexPolygon], radius: float, segments: int
) -> list[FloatArray]:
    """Exact Minkowski sums ``O_i + D_n`` (ccw vertex arrays, m) of each obstacle with the
    circumscribed ``segments``-gon of ``radius``: outer approximations of the grown obstacles.
    """
    if not obstacles:
        return []
    if radius == 0.0:
        return [p.vertices.copy() for p in obstacles]
    disc = circumscribed_polygon(radius, segments)
    if native.available():
        # The same edge merge in C (numpy's per-call overhead dominates for a few obstacles).
        return _grow_native(obstacles, disc)[0]
    m = max(p.vertices.shape[0] for p in obstacles)
    count = len(obstacles)
    # Pad every obstacle to m vertices by repeating its last vertex (zero-length edges).
    V = np.empty((count, m, 2))
    valid = np.zeros((count, m), dtype=bool)
    for i, p in enumerate(obstacles):
        k = p.vertices.shape[0]
        V[i, :k] = p.vertices
        V[i, k:] = p.vertices[-1]
        valid[i, :k] = True
    # Edges of the padded loop: the closing edge is from the last real vertex to vertex 0.
    E = np.roll(V, -1, axis=1) - V
    last = valid.sum(axis=1) - 1
    rows = np.arange(count)
    E[rows, last] = V[rows, 0] - V[rows, last]
    E[~valid] = 0.0
    ED = np.roll(disc, -1, axis=0) - disc
    allE = np.concatenate([E, np.broadcast_to(ED, (count, *ED.shape))], axis=1)
    order = np.argsort(_edge_sort_key(allE), axis=1, kind="stable")
    allE = np.take_along_axis(allE, order[..., None], axis=1)
    p0 = V[rows, _lowest(V, valid)] + disc[_lowest(disc[None], np.ones((1, segments), bool))[0]]
    pts = p0[:, None, :] + np.concatenate([np.zeros((count, 1, 2)), np.cumsum(allE, axis=1)], 1)
    out: list[FloatArray] = []
    n_real = valid.sum(axis=1) + segments
    for i in range(count):
        # The cumulative sum closes the loop; drop the repeated end point.
        out.append(pts[i, : n_real[i]])
    return out


def _grow_native(
    obstacles: Sequence[ConvexPolygon], disc: FloatArray
) -> tuple[list[FloatArray], FloatArray, NDArray[np.int32]]:
    """:func:`grow_obstacles` in C: the per-obstacle arrays (views) and the concatenated
    vertices and offsets they are views of."""
    V, off = native.grow(*native.polygon_arrays([p.vertices for p in obstacles]), disc)
    bounds = off.tolist()
    return [V[bounds[i] : bounds[i + 1]] for i in range(len(obstacles))], V, off


@dataclass(frozen=True)
class CSpace:
    """The configuration space of a disc robot (all lengths m, frame ``map``).

    Attributes:
        field_size: field width and height; the field is ``[0, w] x [0, h]``.
        radius: robot radius.
        segments: sides of the circumscribed polygon replacing the disc.
        excess: the most the grown obstacles extend beyond the exact Minkowski sums.
        grown: per obstacle (input order), the ccw vertices of its grown outer approximation.
        obstacles_union: the union of the grown obstacles (shapely geometry, may be empty).
        shrunk_field: the field shrunk by ``radius`` (where the robot centre may be).
        free: ``shrunk_field`` minus ``obstacles_union``: a shapely Polygon or MultiPolygon
            (possibly empty).
        shell: when ``free`` is one polygon whose holes are grown obstacles as they are
            (the obstacles pairwise apart), its outer ring (unclosed, m); else None.
        hole_mask: with ``shell``: which grown obstacles are the holes of ``free``. The
            triangulation is then fed these arrays directly, without extracting them from
            ``free``.
    """

    field_size: tuple[float, float]
    radius: float
    segments: int
    excess: float
    grown: tuple[FloatArray, ...]
    obstacles_union: shapely.Geometry
    shrunk_field: shapely.Polygon
    free: shapely.Geometry
    shell: FloatArray | None = None
    hole_mask: NDArray[np.bool_] | None = None

    @functools.cached_property
    def grown_arrays(self) -> tuple[FloatArray, NDArray[np.int32]]:
        """The grown obstacles as one (V, 2) vertex array and (n + 1,) int32 offsets."""
        return native.polygon_arrays(list(self.grown))

    def clearance(self, point: ArrayLike) -> float:
        """Signed distance (m) from ``point`` to the boundary of the free region, > 0 inside."""
        p = shapely.Point(np.asarray(point, dtype=np.float64))
        d = float(shapely.distance(p, shapely.boundary(self.free)))
        return d if bool(shapely.intersects(self.free, p)) else -d

    def blocking(self, point: ArrayLike) -> list[tuple[int, float]]:
        """(obstacle index, penetration depth m) of every grown obstacle containing ``point``.

        The depth is the distance from ``point`` to the grown polygon's boundary.
        """
        p = np.asarray(point, dtype=np.float64)
        out: list[tuple[int, float]] = []
        for i, g in enumerate(self.grown):
            poly = ConvexPolygon.from_vertices(g) if g.shape[0] >= 3 else None
            if poly is not None and poly.contains(p, tol=0.0):
                out.append((i, poly.margin(p)))
        return out


def build_cspace(
    field_size: tuple[float, float],
    obstacles: Sequence[ConvexPolygon],
    radius: float,
    tolerance: float = DEFAULT_TOLERANCE,
) -> CSpace:
    """Grow every obstacle by the robot disc (outer polygonal approximation), merge the grown
    obstacles, shrink the field by ``radius`` and return the free region.

    Args:
        field_size: (width, height) of the field ``[0, w] x [0, h]``, m.
        obstacles: convex obstacles, m.
        radius: robot radius, m (>= 0).
        tolerance: the most (m) the polygonal grown obstacle may exceed the exact one.

    Raises:
        CSpaceError: a non-finite or non-positive field size, a bad radius or tolerance.
    """
    w, h = (float(field_size[0]), float(field_size[1]))
    if not (math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0):
        raise CSpaceError(f"field size must be finite and positive, got {field_size}")
    segments = segments_for_tolerance(radius, tolerance)
    flat: tuple[FloatArray, NDArray[np.int32]] | None = None
    if obstacles and radius > 0.0 and native.available():
        grown, V, off = _grow_native(obstacles, circumscribed_polygon(radius, segments))
        flat = (V, off)
    else:
        grown = grow_obstacles(obstacles, radius, segments)
    shrunk = shapely.box(radius, radius, w - radius, h - radius) if 2 * radius < min(w, h) else None
    if shrunk is None or shrunk.is_empty:
        empty = shapely.Polygon()
        return CSpace((w, h), radius, segments, 0.0, tuple(grown), empty, shapely.Polygon(), empty)
    shell: FloatArray | None = None
    hole_mask: NDArray[np.bool_] | None = None
    if grown:
        V, off = flat if flat is not None else native.polygon_arrays(grown)
        rings = shapely.linearrings(V, indices=np.repeat(np.arange(len(grown)), np.diff(off)))
        polys = np.asarray(shapely.polygons(rings))
        inner = _clear_of_each_other(V, off, radius, w, h)
        if inner is not None:
            # No overlaps: the union is the obstacles themselves, and only those reaching the
            # field's edge need an overlay; the others become holes as they are.
            union = shapely.multipolygons(polys)
            base: shapely.Geometry = shrunk
            if not np.all(inner):
                base = shapely.difference(
                    shrunk, shapely.union_all(polys[~inner], grid_size=GRID), grid_size=GRID
                )
            if isinstance(base, shapely.Polygon) and not base.interiors and not base.is_empty:
                outer = shapely.get_exterior_ring(base)
                free = shapely.polygons(outer, holes=rings[inner])
                shell = shapely.get_coordinates(outer)[:-1]
                hole_mask = inner
            else:
                free = _subtract(shrunk, union)
        else:
            union = _fast_union(polys)
            free = _subtract(shrunk, union)
    else:
        union = shapely.Polygon()
        free = shrunk
        shell = shapely.get_coordinates(shapely.get_exterior_ring(shrunk))[:-1]
        hole_mask = np.zeros(0, dtype=bool)
    excess = radius * (1.0 / math.cos(math.pi / segments) * _SAFETY - 1.0) + _MARGIN
    cs = CSpace(
        (w, h), radius, segments, excess, tuple(grown), union, shrunk, free, shell, hole_mask
    )
    if flat is not None:
        cs.__dict__["grown_arrays"] = flat  # prime the cached property with what we have
    return cs


#: Clearance (m) the fast path of :func:`build_cspace` demands between grown obstacles and from
#: the field's edge; closer ones go through the snap-rounded overlays.
_CLEAR = 1e-7


def _clear_of_each_other(
    V: FloatArray, off: NDArray[np.int32], radius: float, w: float, h: float
) -> NDArray[np.bool_] | None:
    """When the grown obstacles (concatenated ccw vertex arrays) are pairwise apart by a clear
    gap, which of them lie strictly inside the shrunk field by a clear gap; else None."""
    if not native.available() or np.any(np.diff(off) < 3):
        return None
    box = (radius, radius, w - radius, h - radius)
    count, inner = native.touching_pairs(V, off, _CLEAR, box)
    return inner if count == 0 else None


def _subtract(shrunk: shapely.Polygon, union: shapely.Geometry) -> shapely.Geometry:
    """``shrunk`` minus the disjoint grown obstacles ``union``, without a full overlay.

    Obstacles strictly inside the shrunk field become holes directly (they are pairwise
    disjoint, so the polygon with holes is valid); only those reaching the field boundary go
    through a (snap-rounded) difference.
    """
    parts = shapely.get_parts(union)
    if parts.size == 0:
        return shrunk
    inner = shapely.contains_properly(shrunk, parts)
    base: shapely.Geometry = shrunk
    if not np.all(inner):
        base = shapely.difference(
            shrunk, shapely.union_all(parts[~inner], grid_size=GRID), grid_size=GRID
        )
    holes = parts[inner]
    if holes.size == 0:
        return base
    comps = shapely.get_parts(base)
    if comps.size == 1:
        c = comps[0]
        old = shapely.get_interior_ring(c, np.arange(shapely.get_num_interior_rings(c)))
        rings = np.concatenate([old, shapely.get_exterior_ring(holes)])
        return shapely.polygons(shapely.get_exterior_ring(c), holes=rings)
    # Several components: give each hole to the component that contains it.
    owner = [int(np.flatnonzero(shapely.contains_properly(comps, h))[0]) for h in holes]
    out = []
    for i, c in enumerate(comps):
        mine = [holes[j].exterior for j in range(holes.size) if owner[j] == i]
        out.append(shapely.Polygon(c.exterior, [*c.interiors, *mine]) if mine else c)
    return shapely.MultiPolygon(out)


def _fast_union(polys: NDArray[np.object_]) -> shapely.Geometry:
    """Union of many convex polygons, merging only the clusters that actually overlap.

    A full cascaded union of a thousand polygons costs far more than unioning the few that
    touch; isolated ones pass through unchanged.
    """
    n = len(polys)
    if n == 1:
        return polys[0]
    tree = shapely.STRtree(polys)
    pairs = tree.query(polys, predicate="intersects")
    a, b = pairs[0], pairs[1]
    keep = a < b
    a, b = a[keep], b[keep]
    if a.size == 0:
        return shapely.multipolygons(polys)
    # Connected components of the overlap graph (union-find on the pairs).
    parent = np.arange(n)

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = int(parent[i])
        return i

    for i, j in zip(a.tolist(), b.tolist(), strict=True):
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    roots = np.array([find(i) for i in range(n)])
    counts = np.bincount(roots, minlength=n)
    single = counts[roots] == 1
    parts: list[shapely.Geometry] = list(polys[single])
    clustered = np.flatnonzero(~single)
    # One small union per cluster of overlapping obstacles (far cheaper than one big union).
    for r in np.unique(roots[clustered]):
        parts.extend(shapely.get_parts(shapely.union_all(polys[roots == r], grid_size=GRID)))
    return shapely.multipolygons(np.asarray(parts, dtype=object))
