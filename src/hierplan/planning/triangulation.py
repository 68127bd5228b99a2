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

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from hierplan.planning.errors import TriangulationError

__all__ = ["TriangleLists", "Triangulation", "triangulate"]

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

    def corners(self, t: int) -> FloatArray:
        """(3, 2) ccw corners of triangle ``t``."""
        return np.asarray(self.points[self.triangles[t]], dtype=np.float64)

    def locate(self, point: ArrayLike, tol: float = 1e-9) -> int:
        """Index of a triangle containing ``point`` (within ``tol`` m), or -1 when none does.

        When the point lies on a shared edge or vertex the triangle with the largest minimum
        barycentric margin is returned, so the choice is stable.
        """
        p = np.asarray(point, dtype=np.float64)
        if len(self) == 0:
            return -1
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


def triangulate(free: shapely.Geometry, tile: bool = False) -> Triangulation:
    """Constrained Delaunay triangulation of a polygonal region with its adjacency graph.

    Args:
        free: a shapely Polygon or MultiPolygon (holes allowed), m.
        tile: cut large regions into tiles first (see the module docstring); off by default
            because on this machine the cutting costs about what it saves.

    Raises:
        TriangulationError: ``free`` is not polygonal or is invalid. An empty region gives an
            empty triangulation (no error): the caller reports that as unreachable.
    """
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
    if not free.is_valid:
        raise TriangulationError(
            f"the free region is not a valid polygon: {shapely.is_valid_reason(free)}"
        )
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
