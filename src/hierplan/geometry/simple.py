"""Simple polygons: any outline that does not cross itself, with a convex decomposition.

A :class:`SimplePolygon` keeps the outline (counter-clockwise, metres, frame ``map``) for
rendering, collision and clearance, and convex ``pieces`` whose union is exactly the polygon,
for consumers that need convex sets (half-plane constraints, Minkowski sums, feasible sets).

* An outline that is convex within :data:`CONVEX_TOLERANCE` (its convex hull lies within that
  distance of it) is taken as its hull: one piece, at most the tolerance larger, never smaller.
* A clearly concave outline is cut into convex pieces by a constrained Delaunay triangulation
  of its own vertices (no Steiner points, so the pieces cover exactly the outline), whose
  triangles are then merged across their diagonals while the union stays convex
  (Hertel-Mehlhorn: at most four times the fewest possible pieces).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from hierplan.geometry.errors import PolygonError
from hierplan.geometry.polygon import (
    ConvexPolygon,
    area_centroid,
    edge_distances,
    is_convex,
    signed_area,
    vertex_loop,
)

__all__ = ["CONVEX_TOLERANCE", "SimplePolygon", "convex_pieces"]

FloatArray = NDArray[np.float64]

#: m: an outline whose convex hull lies within this distance of it counts as convex and is
#: replaced by its hull (a vertex 0.04 mm inside the hull is rounding in a world file, not a
#: notch an obstacle has).
CONVEX_TOLERANCE = 1e-4

#: Relative tolerance (scaled by the polygon size) for repeated and collinear vertices.
_REL_TOL = 1e-9


def _clean(v: FloatArray) -> FloatArray:
    """The loop without repeated vertices and without vertices whose edges are collinear."""
    scale = float(np.ptp(v, axis=0).max())
    d = np.hypot(*(np.roll(v, -1, axis=0) - v).T)
    v = v[d > _REL_TOL * scale]
    changed = True
    while changed and v.shape[0] > 3:
        e = np.roll(v, -1, axis=0) - v
        ep = np.roll(e, 1, axis=0)  # edge into each vertex
        cross = ep[:, 0] * e[:, 1] - ep[:, 1] * e[:, 0]
        dot = np.einsum("ij,ij->i", ep, e)
        flat = (np.abs(cross) <= _REL_TOL * scale * scale) & (dot > 0.0)
        changed = bool(flat.any())
        if changed:
            v = np.delete(v, int(np.argmax(flat)), axis=0)
    return v


def _turn(a: FloatArray, b: FloatArray, c: FloatArray) -> float:
    """Cross product of (b - a) and (c - b): > 0 for a left turn at ``b``."""
    return float((b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]))


def convex_pieces(ccw: FloatArray) -> list[ConvexPolygon]:
    """Convex pieces whose union is the simple counter-clockwise polygon ``ccw`` (n x 2, m,
    no repeated or collinear vertices): a constrained Delaunay triangulation of its vertices,
    merged across diagonals (largest first) while each merged piece stays convex.

    Raises:
        PolygonError: the triangulation does not cover the polygon (a degenerate input).
    """
    scale = float(np.ptp(ccw, axis=0).max())
    index = {(float(x), float(y)): i for i, (x, y) in enumerate(ccw.tolist())}
    tris = shapely.get_parts(shapely.constrained_delaunay_triangles(shapely.Polygon(ccw)))
    pieces: dict[int, list[int]] = {}
    for k, t in enumerate(tris):
        try:
            ids = [index[(float(x), float(y))] for x, y in shapely.get_coordinates(t)[:3]]
        except KeyError:
            raise PolygonError(
                "the triangulation introduced a vertex (degenerate polygon)"
            ) from None
        if _turn(ccw[ids[0]], ccw[ids[1]], ccw[ids[2]]) < 0.0:
            ids.reverse()
        pieces[k] = ids
    area = sum(abs(signed_area(ccw[p])) for p in pieces.values())
    if not math.isclose(area, signed_area(ccw), rel_tol=1e-9, abs_tol=1e-12 * scale * scale):
        raise PolygonError("the triangulation does not cover the polygon (degenerate polygon)")
    owner: dict[tuple[int, int], int] = {}
    for k, p in pieces.items():
        for j in range(len(p)):
            owner[(p[j], p[(j + 1) % len(p)])] = k
    diagonals = {(a, b) for (a, b) in owner if a < b and (b, a) in owner}
    order = sorted(diagonals, key=lambda e: -float(np.hypot(*(ccw[e[1]] - ccw[e[0]]))))
    eps = _REL_TOL * 1e-3 * scale * scale
    next_id = len(pieces)
    for a, b in order:
        p_id, q_id = owner.get((a, b)), owner.get((b, a))
        if p_id is None or q_id is None or p_id == q_id:
            continue
        p, q = pieces[p_id], pieces[q_id]
        # p holds the directed edge a -> b, q holds b -> a; walk p from b round to a, then q
        # from a round to b.
        ip, iq = p.index(b), q.index(a)
        walk_p = p[ip:] + p[:ip]  # b ... a
        walk_q = q[iq:] + q[:iq]  # a ... b
        merged = walk_p + walk_q[1:-1]
        m = len(merged)
        ia, ib = len(walk_p) - 1, 0
        ok = all(
            _turn(ccw[merged[i - 1]], ccw[merged[i]], ccw[merged[(i + 1) % m]]) >= -eps
            for i in (ia, ib)
        )
        if not ok:
            continue
        del pieces[p_id], pieces[q_id]
        del owner[(a, b)], owner[(b, a)]
        pieces[next_id] = merged
        for j in range(m):
            owner[(merged[j], merged[(j + 1) % m])] = next_id
        next_id += 1
    return [ConvexPolygon.from_vertices(ccw[p]) for p in pieces.values()]


@dataclass(frozen=True)
class SimplePolygon:
    """A simple polygon: counter-clockwise ``vertices`` (n x 2, m) and convex ``pieces``
    whose union is the polygon (one piece, the polygon itself, when it is convex).

    Build one with :meth:`from_vertices` (validates, decomposes) or :meth:`from_convex`.
    """

    vertices: FloatArray
    pieces: tuple[ConvexPolygon, ...]

    @classmethod
    def from_convex(cls, polygon: ConvexPolygon) -> SimplePolygon:
        """The convex polygon as its own single piece."""
        return cls(vertices=polygon.vertices, pieces=(polygon,))

    @classmethod
    def from_vertices(
        cls,
        vertices: ArrayLike | Sequence[Sequence[float]],
        convex_tolerance: float = CONVEX_TOLERANCE,
    ) -> SimplePolygon:
        """Validate a vertex loop in either orientation; convex within ``convex_tolerance``
        (m, >= 0) it becomes its convex hull, else it is decomposed (see the module docstring).

        Raises:
            PolygonError: fewer than 3 vertices, a non-finite coordinate, zero area, or a loop
                that crosses or touches itself.
        """
        if not (math.isfinite(convex_tolerance) and convex_tolerance >= 0):
            raise PolygonError(f"convex_tolerance must be >= 0 m, got {convex_tolerance}")
        v = vertex_loop(vertices)
        scale = float(np.ptp(v, axis=0).max())
        if is_convex(v):
            return cls.from_convex(ConvexPolygon.from_vertices(v))  # as given, vertex order too
        v = _clean(v)
        if v.shape[0] < 3:
            raise PolygonError("the polygon has zero area (collinear or repeated vertices)")
        shape = shapely.Polygon(v)
        if not shape.is_valid:
            why = shapely.is_valid_reason(shape)
            raise PolygonError(f"the polygon is self-intersecting ({why})")
        if signed_area(v) < 0:
            v = v[::-1].copy()
        hull = shape.convex_hull
        if shapely.covers(shape.buffer(convex_tolerance, quad_segs=8), hull):
            piece = ConvexPolygon.from_vertices(shapely.get_coordinates(hull)[:-1])
            return cls.from_convex(piece)
        pieces = convex_pieces(v)
        # A spike or sliver thinner than the rounding tolerance loses its tip when its piece
        # drops near-collinear vertices: refuse it rather than under-report the obstacle.
        reach = np.min([-p.margins(v) for p in pieces], axis=0)
        if float(reach.max()) > 1e-7 * scale:
            k = int(np.argmax(reach))
            raise PolygonError(
                f"the polygon is degenerate: vertex {k} ({v[k, 0]}, {v[k, 1]}) ends a spike or "
                "sliver of no width"
            )
        v.setflags(write=False)
        return cls(vertices=v, pieces=tuple(pieces))

    def translated(self, dx: float, dy: float) -> SimplePolygon:
        """The polygon and its pieces moved by (``dx``, ``dy``) m (rigidly; no re-validation)."""
        if dx == 0.0 and dy == 0.0:
            return self
        if self.convex:
            return SimplePolygon.from_convex(self.pieces[0].translated(dx, dy))
        v = self.vertices + np.array([dx, dy])
        v.setflags(write=False)
        return SimplePolygon(vertices=v, pieces=tuple(p.translated(dx, dy) for p in self.pieces))

    @property
    def convex(self) -> bool:
        """Whether the polygon is one convex piece."""
        return len(self.pieces) == 1

    @property
    def area(self) -> float:
        """Area in m^2 (positive)."""
        return signed_area(self.vertices)

    @cached_property
    def centroid(self) -> FloatArray:
        """Area centroid (m) of the outline (that of its pieces together; computed once)."""
        out = area_centroid(self.vertices)
        out.setflags(write=False)  # shared by every caller
        return out

    def contains(self, point: ArrayLike, tol: float = 1e-9) -> bool:
        """Whether ``point`` (m) lies inside or within ``tol`` metres of a piece."""
        return any(p.contains(point, tol) for p in self.pieces)

    def margin(self, point: ArrayLike) -> float:
        """Signed distance (m) from ``point`` to the outline: positive inside, exact."""
        if self.convex:
            return self.pieces[0].margin(point)
        return float(self.margins(np.asarray(point, dtype=np.float64).reshape(1, 2))[0])

    def margins(self, points: ArrayLike) -> FloatArray:
        """:meth:`margin` of each of ``points`` (k x 2, m), vectorised: the distance to the
        nearest edge segment, positive inside the polygon and negative outside."""
        if self.convex:
            return self.pieces[0].margins(points)
        q = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        d = edge_distances(q, self.vertices)
        inside = np.zeros(len(q), dtype=bool)
        for p in self.pieces:
            inside |= p.margins(q) >= 0.0
        out: FloatArray = np.where(inside, d, -d)
        return out
