"""Convex feasible sets from a channel of triangles (the paper's Algorithm A, Sec. III.B.1).

Walking the channel from the start, triangles are merged into the current set while the union
stays convex (the convex hull of the union has the union's area). When the next triangle does
not fit, the set is closed and a new one starts from that triangle *together with the last
triangle of the closed set*, so consecutive sets share a whole triangle and overlap with
positive area. When even those two triangles are not convex together, the new set takes a thin
slice of the previous triangle along the shared edge instead, which always keeps it convex and
still overlaps the previous set with positive area. Finally each set is grown by neighbouring
free triangles (on or off the channel) wherever convexity allows: more room for the optimiser.

Because a set is exactly a union of free triangles (and slices of them), it is convex, lies in
the free region (inside the shrunk field, clear of every grown obstacle), and the union of the
sets covers the whole channel, hence every path through the channel.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from hierplan.geometry import ConvexPolygon
from hierplan.planning.errors import PathOutsideFreeSpaceError, PlanningError
from hierplan.planning.triangulation import Triangulation, triangulate

__all__ = ["feasible_sets_along_path", "feasible_sets_for_channel", "path_channel"]

Point = tuple[float, float]
FloatArray = NDArray[np.float64]

#: Relative slack of the convexity test (hull area vs the union's area) against round-off.
_REL = 1e-9


def _cross(o: Point, a: Point, b: Point) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _hull(points: list[Point]) -> list[Point]:
    """Convex hull, counter-clockwise, collinear points dropped (Andrew's monotone chain)."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts
    lower: list[Point] = []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list[Point] = []
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def _area(poly: list[Point]) -> float:
    s = 0.0
    n = len(poly)
    for i in range(n):
        x0, y0 = poly[i]
        x1, y1 = poly[(i + 1) % n]
        s += x0 * y1 - x1 * y0
    return 0.5 * s


class _Set:
    """A convex union of triangles under construction."""

    __slots__ = ("area", "hull", "partial", "tris")

    def __init__(self, hull: list[Point], area: float, t: int) -> None:
        self.hull = hull
        self.area = area
        self.tris = {t}
        self.partial: set[int] = set()

    def try_add(self, pts: list[Point], area: float) -> list[Point] | None:
        """The hull of the set plus ``pts`` if that equals the union (convexity), else None."""
        hull = _hull(self.hull + pts)
        total = self.area + area
        if _area(hull) <= total * (1.0 + _REL):
            return hull
        return None


def _corners(tri: Triangulation, t: int) -> list[Point]:
    c = tri.points[tri.triangles[t]]
    return [
        (float(c[0, 0]), float(c[0, 1])),
        (float(c[1, 0]), float(c[1, 1])),
        (float(c[2, 0]), float(c[2, 1])),
    ]


def _slice_of(tri: Triangulation, prev: int, t: int, nxt: _Set) -> tuple[list[Point], float] | None:
    """A thin triangle inside ``prev`` on its edge shared with ``t`` that keeps ``nxt`` convex."""
    row = tri.neighbors[prev]
    ks = [k for k in range(3) if row[k] == t]
    if not ks:
        return None
    k = ks[0]
    P = tri.points[tri.triangles[prev]]
    a, b, c = P[k], P[(k + 1) % 3], P[(k + 2) % 3]
    m = 0.5 * (a + b)
    eps = 0.5
    for _ in range(24):
        q = m + eps * (c - m)
        pts = [(float(a[0]), float(a[1])), (float(b[0]), float(b[1])), (float(q[0]), float(q[1]))]
        area = abs(_area(pts))
        hull = nxt.try_add(pts, area)
        # The apex must be a strict hull vertex, or the slice would add no area.
        if hull is not None and pts[2] in hull:
            return hull, area
        eps *= 0.5
    return None


def _add_point(hull: list[Point], c: Point, area: float) -> tuple[list[Point], float] | None:
    """Insert ``c`` into the convex ccw ``hull``; ``(new hull, added area)`` when the added area
    equals ``area`` (so hull + triangle stays convex), else None.

    A triangle that shares an edge with the set has two corners in it already, so the hull of
    the union is the hull with the third corner added: the edges ``c`` sees are replaced by two
    edges through ``c`` and the area grows by the triangles they span.
    """
    n = len(hull)
    cx, cy = c
    added = 0.0
    vis: list[bool] = []
    tol = -1e-13 * (1.0 + cx * cx + cy * cy)
    for i in range(n):
        (x0, y0), (x1, y1) = hull[i], hull[i + 1 if i + 1 < n else 0]
        cr = (x1 - x0) * (cy - y0) - (y1 - y0) * (cx - x0)
        if cr < tol:
            vis.append(True)
            added -= cr
        else:
            vis.append(False)
    added *= 0.5
    if added <= 0.0 or added > area * (1.0 + _REL) + 1e-18:
        return None
    # The visible edges form one run (cyclically); replace their inner vertices by c.
    first = next(i for i in range(n) if vis[i] and not vis[i - 1])
    run = 0
    while vis[(first + run) % n]:
        run += 1
    out = [hull[(first + run + k) % n] for k in range(n - run + 1)]
    out.append(c)
    return out, added


def feasible_sets_for_channel(
    tri: Triangulation, channel: Sequence[int], grow: bool = True, grow_passes: int = 3
) -> list[ConvexPolygon]:
    """Algorithm A over an edge-connected ``channel`` (triangle indices, start to goal).

    Returns the sets in order from the start's to the goal's; consecutive sets overlap with
    positive area; their union contains every channel triangle.

    Raises:
        PlanningError: two consecutive channel triangles do not share an edge, or a set
            degenerates (should not happen for a valid triangulation).
    """
    if not channel:
        return []
    lists = tri.as_lists
    areas, corners, tris, nbr = lists.areas, lists.corners, lists.triangles, lists.neighbors

    def corner_pts(t: int) -> list[Point]:
        c = corners[t]
        return [(c[0][0], c[0][1]), (c[1][0], c[1][1]), (c[2][0], c[2][1])]

    def third(t: int, u: int) -> Point:
        """The corner of ``u`` not on its edge shared with ``t``."""
        shared = set(tris[t])
        for k in range(3):
            if tris[u][k] not in shared:
                x, y = corners[u][k]
                return (x, y)
        raise PlanningError(f"triangles {t} and {u} share all corners")

    def try_add(s: _Set, t_from: int, u: int) -> bool:
        res = _add_point(s.hull, third(t_from, u), areas[u])
        if res is None:
            return False
        s.hull, s.area = res[0], s.area + res[1]
        s.tris.add(u)
        return True

    sets: list[_Set] = []
    t0 = channel[0]
    cur = _Set(corner_pts(t0), areas[t0], t0)
    for j in range(1, len(channel)):
        t = channel[j]
        if t in cur.tris:
            continue
        prev = channel[j - 1]
        if t not in nbr[prev]:
            raise PlanningError(f"channel triangles {prev} and {t} do not share an edge")
        if try_add(cur, prev, t):
            cur.partial.discard(t)
            continue
        sets.append(cur)
        nxt = _Set(corner_pts(t), areas[t], t)
        if not try_add(nxt, t, prev):
            sl = _slice_of(tri, prev, t, nxt)
            if sl is None:
                raise PlanningError(f"cannot overlap the sets at triangles {prev} and {t}")
            nxt.hull, nxt.area = sl[0], nxt.area + sl[1]
            nxt.partial.add(prev)
        cur = nxt
    sets.append(cur)
    if grow:
        for s in sets:
            for _ in range(grow_passes):
                changed = False
                cand: dict[int, int] = {}
                for t in s.tris:
                    for u in nbr[t]:
                        if u >= 0 and u not in s.tris and u not in s.partial:
                            cand.setdefault(u, t)
                for u in sorted(cand, key=lambda i: -areas[i]):
                    if u not in s.tris and try_add(s, cand[u], u):
                        changed = True
                if not changed:
                    break
    return _to_polygons([s.hull for s in sets])


def _to_polygons(hulls: list[list[Point]]) -> list[ConvexPolygon]:
    """Convex polygons from ccw hulls (already convex, collinear points dropped), in one batch.

    Building each through :meth:`ConvexPolygon.from_vertices` would re-validate what the hull
    construction guarantees, at a cost of a millisecond or so per set.
    """
    if not hulls:
        return []
    sizes = [len(h) for h in hulls]
    if min(sizes) < 3:
        raise PlanningError("a feasible set degenerated to fewer than 3 vertices")
    V = np.array([p for h in hulls for p in h], dtype=np.float64)
    idx = np.arange(V.shape[0])
    starts = np.repeat(np.cumsum([0, *sizes[:-1]]), sizes)
    nxt = np.where(idx + 1 == starts + np.repeat(sizes, sizes), starts, idx + 1)
    E = V[nxt] - V
    N = np.column_stack([E[:, 1], -E[:, 0]])
    norm = np.hypot(N[:, 0], N[:, 1])
    if np.any(norm <= 0.0):
        raise PlanningError("a feasible set has a repeated vertex")
    N /= norm[:, None]
    B = np.einsum("ij,ij->i", N, V)
    out: list[ConvexPolygon] = []
    o = 0
    for k in sizes:
        out.append(ConvexPolygon(vertices=V[o : o + k], A=N[o : o + k], b=B[o : o + k]))
        o += k
    return out


def _bridge(tri: Triangulation, a: int, b: int, limit: int = 10_000) -> list[int]:
    """Shortest edge-connected triangle walk from ``a`` to ``b`` (exclusive of ``a``)."""
    prev = {a: -1}
    q = deque([a])
    nbr = tri.neighbors
    while q and len(prev) < limit:
        t = q.popleft()
        if t == b:
            break
        for u in nbr[t]:
            u = int(u)
            if u >= 0 and u not in prev:
                prev[u] = t
                q.append(u)
    if b not in prev:
        raise PathOutsideFreeSpaceError(
            f"the path jumps between triangles {a} and {b}, which are not connected in free space"
        )
    walk = [b]
    while prev[walk[-1]] != a:
        walk.append(prev[walk[-1]])
    walk.reverse()
    return walk


def path_channel(tri: Triangulation, path_xy: ArrayLike) -> list[int]:
    """The triangles a polyline crosses (paper Eq. 1), in order along it, made edge-connected.

    Where the polyline passes exactly through a vertex, the triangles around it are bridged by
    a shortest walk through the adjacency graph.

    Raises:
        PathOutsideFreeSpaceError: the polyline starts outside every triangle.
    """
    p = np.asarray(path_xy, dtype=np.float64).reshape(-1, 2)
    first = tri.locate(p[0])
    if first < 0:
        raise PathOutsideFreeSpaceError(
            f"the path starts at ({p[0, 0]:.3f}, {p[0, 1]:.3f}), outside the free region"
        )
    seq = [first]
    if p.shape[0] >= 2:
        polys = shapely.polygons(tri.points[tri.triangles])
        tree = shapely.STRtree(polys)
        for i in range(p.shape[0] - 1):
            seg = shapely.LineString(p[i : i + 2])
            seglen = float(seg.length)
            if seglen == 0.0:
                continue
            hits = tree.query(seg, predicate="intersects")
            if hits.size == 0:
                continue
            inter = shapely.intersection(polys[hits], seg)
            lengths = shapely.length(inter)
            keep = lengths > 1e-9 * seglen
            hits, inter = hits[keep], inter[keep]
            s = shapely.line_locate_point(seg, shapely.centroid(inter))
            seq.extend(int(h) for h in hits[np.argsort(s, kind="stable")])
    last = tri.locate(p[-1])
    if last >= 0:
        seq.append(last)
    chain: list[int] = [seq[0]]
    for t in seq[1:]:
        if t == chain[-1]:
            continue
        if t in tri.neighbors[chain[-1]]:
            chain.append(t)
        else:
            chain.extend(_bridge(tri, chain[-1], t))
    return chain


def feasible_sets_along_path(
    free: shapely.Polygon | shapely.MultiPolygon,
    path_xy: ArrayLike,
    start: ArrayLike,
    goal: ArrayLike,
    grow: bool = True,
    tolerance: float = 1e-6,
) -> list[ConvexPolygon]:
    """Convex feasible sets along a given path through a given free region.

    Triangulates ``free`` (constrained Delaunay), takes the triangles the polyline
    ``start -> path_xy -> goal`` crosses (paper Eq. 1) and runs Algorithm A with overlap and
    growth (:func:`feasible_sets_for_channel`). The guarantees are those of the known-map
    planner: convex sets inside ``free``, ordered start to goal, consecutive ones overlapping with
    positive area, their union containing the polyline.

    Args:
        free: the free region of the robot centre (already shrunk / grown), m.
        path_xy: (n, 2) waypoints, m; may be empty.
        start: (x, y) or (x, y, theta); only x, y are used.
        goal: (x, y).
        grow: grow the sets with neighbouring free triangles.
        tolerance: how far (m) the polyline may stray outside ``free`` (round-off).

    Raises:
        PathOutsideFreeSpaceError: the polyline leaves ``free`` by more than ``tolerance``.
        TriangulationError: ``free`` is not a valid polygonal region.
    """
    s = np.asarray(start, dtype=np.float64).reshape(-1)[:2]
    g = np.asarray(goal, dtype=np.float64).reshape(-1)[:2]
    mid = np.asarray(path_xy, dtype=np.float64).reshape(-1, 2)
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(g)) and np.all(np.isfinite(mid))):
        raise PathOutsideFreeSpaceError("start, goal or path has a NaN or infinite coordinate")
    poly = np.vstack([s, mid, g])
    d = np.hypot(*np.diff(poly, axis=0).T)
    poly = poly[np.concatenate([[True], d > 0.0])]
    tri = triangulate(free)
    geom: shapely.Geometry = (
        shapely.LineString(poly) if poly.shape[0] >= 2 else shapely.Point(poly[0])
    )
    outside = shapely.difference(geom, free)
    stray = float(shapely.length(outside)) if poly.shape[0] >= 2 else 0.0
    if stray > tolerance or (poly.shape[0] < 2 and not free.buffer(tolerance).covers(geom)):
        raise PathOutsideFreeSpaceError(
            f"the path runs {stray:.4f} m outside the free region (tolerance {tolerance} m)"
        )
    for label, pt in (("start", s), ("goal", g)):
        if tri.locate(pt, tol=tolerance) < 0:
            raise PathOutsideFreeSpaceError(
                f"the {label} ({pt[0]:.3f}, {pt[1]:.3f}) is outside the free region"
            )
    if math.isfinite(stray) and poly.shape[0] < 2:
        return feasible_sets_for_channel(tri, [tri.locate(s, tol=tolerance)], grow=grow)
    return feasible_sets_for_channel(tri, path_channel(tri, poly), grow=grow)
