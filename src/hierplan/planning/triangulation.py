"""Constrained Delaunay triangulation of the free region and its triangle adjacency graph.

The free region (a polygon with holes, or several) is triangulated with GEOS's constrained
Delaunay triangulator (``shapely.constrained_delaunay_triangles``). Every triangle edge joins
two vertices of the region and the region's edges are triangle edges, so no triangle crosses an
obstacle. Optionally (``tile=True``) a large region is first cut into tiles along grid lines and each
tile is triangulated on its own: the cut points lie on both sides of every tile line, so the
triangles still meet edge to edge and form one adjacency graph (each tile's triangulation is
constrained Delaunay within its tile).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from hierplan.planning import native
from hierplan.planning.errors import PlanningError, TriangulationError

__all__ = ["BACKENDS", "TriangleLists", "Triangulation", "triangulate", "triangulate_holes"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Aim for at most about this many region vertices per tile (the triangulator is superlinear).
_VERTICES_PER_TILE = 600

#: Snap grid (m) of the tile cuts, so both sides of a tile line get identical cut points.
_GRID = 1e-9


@dataclass(frozen=True)
class TriangleLists:
    """Plain-list views of a :class:`Triangulation` (see :attr:`Triangulation.as_lists`)."""

    corners: list[list[list[float]]]
    xs: list[list[float]]
    ys: list[list[float]]
    triangles: list[list[int]]
    neighbors: list[list[int]]
    areas: list[float]


@dataclass(frozen=True)
class Triangulation:
    """Triangles of the free region (m, frame ``map``).

    Attributes:
        points: (V, 2) vertex coordinates.
        triangles: (T, 3) vertex indices, counter-clockwise.
        neighbors: (T, 3); ``neighbors[t, k]`` is the triangle across edge ``k`` of ``t`` (from
            vertex ``k`` to vertex ``k + 1``), or -1 on the region boundary.
        areas: (T,) triangle areas, m^2.
        centroids: (T, 2).
        tiles: number of tiles the region was cut into before triangulating.
    """

    points: FloatArray
    triangles: IntArray
    neighbors: IntArray
    areas: FloatArray
    centroids: FloatArray
    tiles: int = 1

    def __len__(self) -> int:
        return int(self.triangles.shape[0])

    @functools.cached_property
    def as_lists(self) -> TriangleLists:
        """The arrays as nested Python lists (computed once): the searches and Algorithm A
        index single triangles in tight loops, where numpy scalar access is slow."""
        P = self.points[self.triangles]
        return TriangleLists(
            corners=P.tolist(),
            xs=P[..., 0].tolist(),
            ys=P[..., 1].tolist(),
            triangles=self.triangles.tolist(),
            neighbors=self.neighbors.tolist(),
            areas=self.areas.tolist(),
        )

    @functools.cached_property
    def native_arrays(self) -> tuple[FloatArray, NDArray[np.int32]]:
        """(T, 3, 2) float64 corners and (T, 3) int32 neighbours, C-contiguous (computed once),
        for the native kernels."""
        P = np.ascontiguousarray(self.points[self.triangles], dtype=np.float64)
        return P, np.ascontiguousarray(self.neighbors, dtype=np.int32)

    def corners(self, t: int) -> FloatArray:
        """(3, 2) ccw corners of triangle ``t``."""
        return np.asarray(self.points[self.triangles[t]], dtype=np.float64)

    def locate(self, point: ArrayLike, tol: float = 1e-9) -> int:
        """Index of a triangle containing ``point`` (within ``tol`` m), or -1 when none does.

        When the point lies on a shared edge or vertex the triangle with the largest minimum
        barycentric margin is returned, so the choice is stable.
        """
        if len(self) == 0:
            return -1
        p = np.asarray(point, dtype=np.float64)
        if native.available():
            t, margin = native.locate(self.native_arrays[0], float(p[0]), float(p[1]))
            return t if margin >= -tol else -1
        P = self.points[self.triangles]
        a, b, c = P[:, 0], P[:, 1], P[:, 2]

        def side(u: FloatArray, v: FloatArray) -> FloatArray:
            e = v - u
            n = np.hypot(e[:, 0], e[:, 1])
            return np.asarray((e[:, 0] * (p[1] - u[:, 1]) - e[:, 1] * (p[0] - u[:, 0])) / n)

        m = np.minimum(np.minimum(side(a, b), side(b, c)), side(c, a))
        best = int(np.argmax(m))
        return best if m[best] >= -tol else -1


def _tile_boxes(
    bounds: tuple[float, float, float, float], n_vertices: int
) -> list[shapely.Polygon]:
    minx, miny, maxx, maxy = bounds
    tiles = max(1, math.ceil(n_vertices / _VERTICES_PER_TILE))
    w, h = maxx - minx, maxy - miny
    # Near-square tiles: nx / ny follows the aspect ratio.
    nx = max(1, round(math.sqrt(tiles * w / h))) if h > 0 else tiles
    ny = max(1, math.ceil(tiles / nx))
    if nx * ny == 1:
        return []
    xs = np.linspace(minx, maxx, nx + 1)
    ys = np.linspace(miny, maxy, ny + 1)
    return [shapely.box(xs[i], ys[j], xs[i + 1], ys[j + 1]) for i in range(nx) for j in range(ny)]


#: Triangulation backends: ``"auto"`` (Triangle when installed, else GEOS), ``"triangle"``
#: (J. R. Shewchuk's Triangle through the ``triangle`` package), ``"geos"``
#: (``shapely.constrained_delaunay_triangles``).
BACKENDS = ("auto", "triangle", "geos")

try:
    import triangle as _triangle  # type: ignore[import-untyped]
except ImportError:  # pragma: no cover - the lock installs it; GEOS serves without it
    _triangle = None


def triangle_available() -> bool:
    """Whether the ``triangle`` package (the fast constrained Delaunay backend) imports."""
    return _triangle is not None


def triangulate(
    free: shapely.Geometry, tile: bool = False, backend: str = "auto", validate: bool = True
) -> Triangulation:
    """Constrained Delaunay triangulation of a polygonal region with its adjacency graph.

    Args:
        free: a shapely Polygon or MultiPolygon (holes allowed), m.
        tile: cut large regions into tiles first (see the module docstring); off by default
            because on this machine the cutting costs about what it saves. GEOS only.
        backend: one of :data:`BACKENDS`. Triangle (exact predicates, divide and conquer) is
            about ten times faster than GEOS on a thousand obstacles; both give a constrained
            Delaunay triangulation of the same vertices.
        validate: check ``free`` with GEOS's validity test first (callers that built it
            themselves, such as :func:`~hierplan.planning.known.plan_known`, may skip it).

    Raises:
        TriangulationError: ``free`` is not polygonal or is invalid, or an unknown backend.
            An empty region gives an empty triangulation (no error): the caller reports that as
            unreachable.
    """
    if backend not in BACKENDS:
        raise TriangulationError(
            f"unknown triangulation backend {backend!r} (have: {', '.join(BACKENDS)})"
        )
    if backend == "triangle" and _triangle is None:
        raise TriangulationError("the triangle package is not installed (`make setup`)")
    if not isinstance(free, shapely.Polygon | shapely.MultiPolygon):
        if isinstance(free, shapely.GeometryCollection) and free.is_empty:
            free = shapely.Polygon()
        else:
            raise TriangulationError(
                f"the free region must be a Polygon or MultiPolygon, got {free.geom_type}"
            )
    if free.is_empty:
        z = np.zeros((0, 3), dtype=np.intp)
        return Triangulation(np.zeros((0, 2)), z, z.copy(), np.zeros(0), np.zeros((0, 2)))
    if validate and not free.is_valid:
        raise TriangulationError(
            f"the free region is not a valid polygon: {shapely.is_valid_reason(free)}"
        )
    if not tile and backend != "geos" and _triangle is not None:
        return _triangulate_triangle(free)
    boxes = _tile_boxes(free.bounds, int(shapely.get_num_coordinates(free))) if tile else []
    if boxes:
        pieces = shapely.intersection(free, np.array(boxes, dtype=object), grid_size=_GRID)
        polys = [
            g
            for g in shapely.get_parts(pieces)
            if isinstance(g, shapely.Polygon | shapely.MultiPolygon)
        ]
        regions = [g for g in polys if not g.is_empty]
    else:
        regions = [free]
    # Every triangle is a closed 4-point ring with no holes, so the flat coordinate list of the
    # collections is 4 points per triangle.
    coords = shapely.get_coordinates(
        shapely.constrained_delaunay_triangles(np.array(regions, dtype=object))
    )
    if coords.shape[0] == 0:
        z = np.zeros((0, 3), dtype=np.intp)
        return Triangulation(np.zeros((0, 2)), z, z.copy(), np.zeros(0), np.zeros((0, 2)))
    rings = coords.reshape(-1, 4, 2)[:, :3].copy()
    # Orient counter-clockwise and drop degenerate slivers (zero area to round-off).
    e1 = rings[:, 1] - rings[:, 0]
    e2 = rings[:, 2] - rings[:, 0]
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    cw = cross < 0
    rings[cw] = rings[cw][:, ::-1]
    area = 0.5 * np.abs(cross)
    scale = max(1e-12, float(np.ptp(rings.reshape(-1, 2), axis=0).max()))
    keep = area > 1e-12 * scale * scale
    rings, area = rings[keep], area[keep]
    # Shared corners come out of GEOS bit-identical: dedupe them as complex numbers (a 1-D sort,
    # ten times faster than np.unique over rows).
    flat = np.ascontiguousarray(rings.reshape(-1, 2)).view(np.complex128).ravel()
    uniq, inv = np.unique(flat, return_inverse=True)
    points = np.column_stack([uniq.real, uniq.imag])
    tris = inv.reshape(-1, 3).astype(np.intp)
    nbr = _neighbors(tris, points.shape[0])
    return Triangulation(
        points=points,
        triangles=tris,
        neighbors=nbr,
        areas=area,
        centroids=rings.mean(axis=1),
        tiles=max(1, len(boxes)),
    )


def _neighbors(tris: IntArray, n_points: int) -> IntArray:
    """``neighbors[t, k]``: the triangle sharing edge (tris[t,k], tris[t,k+1]), or -1."""
    T = tris.shape[0]
    u = tris.reshape(-1)
    v = np.roll(tris, -1, axis=1).reshape(-1)
    key = np.minimum(u, v).astype(np.int64) * n_points + np.maximum(u, v)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    same = np.flatnonzero(ks[1:] == ks[:-1])
    nbr = np.full(3 * T, -1, dtype=np.intp)
    a, b = order[same], order[same + 1]
    nbr[a] = b // 3
    nbr[b] = a // 3
    return nbr.reshape(T, 3)


def triangulate_holes(
    shell: FloatArray, vertices: FloatArray, offsets: NDArray[np.int32]
) -> Triangulation:
    """Constrained Delaunay triangulation (Triangle) of the simple polygon ``shell`` (unclosed
    ring, m) with convex ccw holes (concatenated ``vertices``, int32 ``offsets``) that are
    pairwise disjoint and strictly inside it (what
    :class:`~hierplan.planning.cspace.CSpace` records as ``shell`` and ``hole_mask``): the same
    triangulation as :func:`triangulate` of that polygon, without going through its shapely
    rings.

    Raises:
        TriangulationError: the triangle package is missing, or two vertices coincide.
    """
    if _triangle is None:
        raise TriangulationError("the triangle package is not installed (`make setup`)")
    S = np.asarray(shell, dtype=np.float64).reshape(-1, 2)
    V = np.asarray(vertices, dtype=np.float64).reshape(-1, 2)
    off = np.asarray(offsets, dtype=np.intp)
    m, n = S.shape[0], V.shape[0]
    pts = np.concatenate([S, V])
    idx = np.arange(m + n, dtype=np.int32)
    nxt = idx + 1
    nxt[m - 1] = 0
    if off.size > 1:
        nxt[off[1:] - 1 + m] = off[:-1] + m  # each hole ring closes on its first vertex
    segments = np.column_stack([idx, nxt])
    data: dict[str, FloatArray | NDArray[np.int32]] = {"vertices": pts, "segments": segments}
    if off.size > 1:
        # The vertex mean of a convex polygon lies strictly inside it.
        data["holes"] = np.add.reduceat(V, off[:-1], axis=0) / np.diff(off)[:, None]
    flat = np.ascontiguousarray(pts).view(np.complex128).ravel()
    if np.unique(flat).size != flat.size:
        raise TriangulationError("two vertices of the region coincide")
    return _from_triangle(_triangle.triangulate(data, "pnQBP"), pts)


def _from_triangle(out: dict[str, Any], vertices: FloatArray) -> Triangulation:
    """A :class:`Triangulation` from Triangle's output (ccw triangles, ``n`` neighbours)."""
    if "triangles" not in out or len(out["triangles"]) == 0:
        z = np.zeros((0, 3), dtype=np.intp)
        return Triangulation(np.zeros((0, 2)), z, z.copy(), np.zeros(0), np.zeros((0, 2)))
    points = np.asarray(out.get("vertices", vertices), dtype=np.float64).reshape(-1, 2)
    if native.available():
        scale = max(1e-12, float(np.ptp(points, axis=0).max()))
        try:
            t, nb, nb32, area, cent, corners = native.triangle_arrays(
                points, out["triangles"], out["neighbors"], 1e-12 * scale * scale
            )
        except PlanningError:
            pass  # a clockwise or degenerate triangle: the general path below
        else:
            mesh = Triangulation(
                points=points, triangles=t, neighbors=nb, areas=area, centroids=cent
            )
            mesh.__dict__["native_arrays"] = (corners, nb32)  # prime the cached property
            return mesh
    tris = np.asarray(out["triangles"], dtype=np.intp).reshape(-1, 3)
    P = points[tris]
    e1 = P[:, 1] - P[:, 0]
    e2 = P[:, 2] - P[:, 0]
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    cw = cross < 0
    if np.any(cw):  # Triangle writes ccw triangles; keep the invariant whatever happens
        tris[cw] = tris[cw][:, ::-1]
        P = points[tris]
    area = 0.5 * np.abs(cross)
    scale = max(1e-12, float(np.ptp(points, axis=0).max()))
    keep_t = area > 1e-12 * scale * scale
    if np.all(keep_t) and not np.any(cw):
        # neighbors[t, i] is the triangle opposite vertex i: across edge (i+1, i+2), which is
        # our edge k = i + 1.
        nb = np.asarray(out["neighbors"], dtype=np.intp).reshape(-1, 3)
        nbr = nb[:, [2, 0, 1]]
    else:
        tris, area, P = tris[keep_t], area[keep_t], P[keep_t]
        nbr = _neighbors(tris, points.shape[0])
    return Triangulation(
        points=points,
        triangles=tris,
        neighbors=nbr,
        areas=area,
        centroids=P.mean(axis=1),
    )


def _triangulate_triangle(free: shapely.Polygon | shapely.MultiPolygon) -> Triangulation:
    """:func:`triangulate` through Triangle: the region's rings as a planar straight-line graph
    (every ring edge a segment), one point inside each hole to eat it from."""
    assert _triangle is not None
    polys = shapely.get_parts(free)
    n_int = shapely.get_num_interior_rings(polys)
    rings = shapely.get_rings(polys)  # per polygon: exterior, then interiors
    coords, ring_of = shapely.get_coordinates(rings, return_index=True)
    # Rings are closed: drop each ring's repeated last point.
    last = np.flatnonzero(np.diff(ring_of, append=-1) != 0)
    keep = np.ones(coords.shape[0], dtype=bool)
    keep[last] = False
    pts, ring_of = coords[keep], ring_of[keep]
    # Shared coordinates (a hole touching the shell at a vertex) must be one vertex.
    flat = np.ascontiguousarray(pts).view(np.complex128).ravel()
    uniq, inv = np.unique(flat, return_inverse=True)
    vertices = np.column_stack([uniq.real, uniq.imag])
    idx = np.arange(pts.shape[0])
    starts = np.flatnonzero(np.diff(ring_of, prepend=-1) != 0)
    ends = np.append(starts[1:], pts.shape[0])
    nxt = idx + 1
    nxt[ends - 1] = starts
    segments = np.column_stack([inv, inv[nxt]]).astype(np.int32)
    segments = segments[segments[:, 0] != segments[:, 1]]
    data: dict[str, FloatArray | NDArray[np.int32]] = {
        "vertices": vertices,
        "segments": segments,
    }
    # Interior rings: which entries of ``rings`` are holes (each polygon's rings after its first).
    first = np.concatenate([[0], np.cumsum(n_int + 1)[:-1]])
    is_hole = np.ones(rings.size, dtype=bool)
    is_hole[first] = False
    if np.any(is_hole):
        hole_polys = shapely.polygons(rings[is_hole])
        hp = shapely.get_coordinates(shapely.point_on_surface(hole_polys))
        # A hole point inside the region (another component nested in the hole) would eat it:
        # take a point of the hole minus the region instead (rare, so per hole).
        bad = np.flatnonzero(shapely.intersects_xy(free, hp[:, 0], hp[:, 1]))
        for j in bad.tolist():
            rest = shapely.difference(hole_polys[j], free)
            hp[j] = shapely.get_coordinates(shapely.point_on_surface(rest))[0]
        data["holes"] = hp
    return _from_triangle(_triangle.triangulate(data, "pnQBP"), vertices)
