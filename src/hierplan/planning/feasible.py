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

import itertools
import math
from collections import deque
from collections.abc import Sequence

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from hierplan.geometry import ConvexPolygon, clip_halfplane
from hierplan.planning import native
from hierplan.planning.errors import PathOutsideFreeSpaceError, PlanningError
from hierplan.planning.triangulation import Triangulation, triangulate

__all__ = [
    "feasible_sets_along_path",
    "feasible_sets_for_channel",
    "feasible_sets_inflated",
    "path_channel",
]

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


def _to_polygons(hulls: Sequence[Sequence[Point]] | Sequence[FloatArray]) -> list[ConvexPolygon]:
    """Convex polygons from ccw hulls (already convex, collinear points dropped), in one batch.

    Building each through :meth:`ConvexPolygon.from_vertices` would re-validate what the hull
    construction guarantees, at a cost of a millisecond or so per set.
    """
    if not hulls:
        return []
    sizes = [len(h) for h in hulls]
    if min(sizes) < 3:
        raise PlanningError("a feasible set degenerated to fewer than 3 vertices")
    V = np.vstack([np.asarray(h, dtype=np.float64).reshape(-1, 2) for h in hulls])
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


def path_channel(tri: Triangulation, path_xy: ArrayLike, tol: float = 1e-9) -> list[int]:
    """The triangles a polyline crosses (paper Eq. 1), in order along it, made edge-connected.

    Where the polyline passes exactly through a vertex, the triangles around it are bridged by
    a shortest walk through the adjacency graph. ``tol`` (m): how far outside every triangle
    the polyline's ends may lie (then the nearest triangle counts).

    Raises:
        PathOutsideFreeSpaceError: the polyline starts outside every triangle.
    """
    p = np.asarray(path_xy, dtype=np.float64).reshape(-1, 2)
    first = tri.locate(p[0], tol=tol)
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
    last = tri.locate(p[-1], tol=tol)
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
    # The ends were located within ``tolerance`` above; the channel must agree (a start just
    # outside the polygonal free region, within the tolerance, passed the check and then
    # failed here with "the path starts ... outside the free region").
    return feasible_sets_for_channel(tri, path_channel(tri, poly, tol=tolerance), grow=grow)


# -- Inflated sets: one large convex region per path segment ---------------------------------
#
# Algorithm A's sets are unions of mesh triangles. Between two grown obstacles (polygons with
# many short edges) the constrained Delaunay mesh zig-zags across the passage, so the sets come
# out as long thin strips *across* the path: a path segment then crosses several slivers a few
# centimetres thick whose pairwise overlaps are single thin triangles, and a B-spline piece of a
# robot that cannot reverse rarely fits. Here each path segment instead gets the convex region
# obtained by cutting the shrunk field with one separating line per grown obstacle (the nearest
# first, as IRIS does for ellipsoids): the region contains the whole segment, is clear of every
# grown obstacle and is typically as wide as the gap between the obstacles around the segment.


def _point_segments(p: FloatArray, s0: FloatArray, s1: FloatArray) -> FloatArray:
    """Nearest points to ``p`` (... x 2) on the segments ``s0 -> s1`` (broadcast)."""
    d = s1 - s0
    dd = np.einsum("...i,...i->...", d, d)
    t = np.einsum("...i,...i->...", p - s0, d) / np.where(dd > 0.0, dd, 1.0)
    out: FloatArray = s0 + np.clip(t, 0.0, 1.0)[..., None] * d
    return out


def _nearest(a: FloatArray, b: FloatArray, V: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """Mutually nearest points (on segment ``a b``, on the boundary of convex ``V``) and their
    distance (m)."""
    W = np.roll(V, -1, axis=0)
    qa, qb = _point_segments(a, V, W), _point_segments(b, V, W)
    qv = _point_segments(V, a, b)
    da, db = np.hypot(*(qa - a).T), np.hypot(*(qb - b).T)
    dv = np.hypot(*(qv - V).T)
    i, j, k = int(np.argmin(da)), int(np.argmin(db)), int(np.argmin(dv))
    best = min(da[i], db[j], dv[k])
    if best == da[i]:
        return a, qa[i], float(da[i])
    if best == db[j]:
        return b, qb[j], float(db[j])
    return qv[k], V[k], float(dv[k])


def _touching_line(
    a: FloatArray, b: FloatArray, V: FloatArray, q: FloatArray, tol: float
) -> FloatArray | None:
    """Unit normal ``n`` of a line through ``q`` (a boundary point of convex ``V`` that the
    segment ``a b`` touches) with ``V`` on its side ``n . (x - q) >= 0`` and the segment on the
    other, turned as far from the segment as the obstacle's normal cone at ``q`` allows; None when
    the segment enters ``V``."""
    W = np.roll(V, -1, axis=0)
    E = W - V
    ln = np.hypot(*E.T)
    keep = ln > 0.0
    V, E, ln = V[keep], E[keep], ln[keep]
    N = np.column_stack([-E[:, 1], E[:, 0]]) / ln[:, None]  # inward for ccw: towards V
    on = np.hypot(*(_point_segments(q, V, V + E) - q).T) <= tol
    normals = N[on]
    if normals.shape[0] == 0:
        return None
    d = b - a
    dn = float(np.hypot(*d))
    cands = [*normals, normals.sum(axis=0)]
    if dn > 0.0:
        perp = np.array([-d[1], d[0]]) / dn
        cands += [perp, -perp]
    best: FloatArray | None = None
    best_val = -math.inf
    for n in cands:
        nn = float(np.hypot(*n))
        if nn == 0.0:
            continue
        n = n / nn
        # In the normal cone: V lies on the far side of the line through q.
        if np.min((V - q) @ n) < -tol:
            continue
        s = max(float((a - q) @ n), float((b - q) @ n))
        if s > tol:
            continue
        # The line turned as far away from the segment as the cone allows: the segment then
        # runs into the region's interior instead of along its edge (two lines parallel to
        # the segment, at its two ends, would leave a region of zero width).
        val = -float((a - q) @ n) - float((b - q) @ n)
        if val > best_val:
            best, best_val = n, val
    return best


def _segment_region(
    a: FloatArray,
    b: FloatArray,
    box: FloatArray,
    grown: Sequence[FloatArray],
    lo: FloatArray,
    hi: FloatArray,
    tol: float,
    normals: dict[int, FloatArray],
) -> FloatArray:
    """The convex region around segment ``a b``: ``box`` cut by a separating line per grown
    obstacle (``lo``/``hi``: their bounding boxes; ``normals``: a cache of their edge normals),
    nearest obstacle first.

    Raises:
        PlanningError: the segment enters a grown obstacle.
    """
    smin, smax = np.minimum(a, b), np.maximum(a, b)
    gap = np.maximum(0.0, np.maximum(lo - smax, smin - hi))
    bound = np.hypot(gap[:, 0], gap[:, 1])  # a lower bound on each obstacle's distance
    region = box
    order = np.argsort(bound, kind="stable")
    pos = 0
    while pos < order.size:
        # The region only shrinks, so an obstacle found outside it stays outside. Candidates:
        # within the region's farthest point from the segment (one of its vertices, as the
        # distance to a convex set is convex) and overlapping the region's bounding box.
        far = float(np.max(np.hypot(*(_point_segments(region, a, b) - region).T)))
        rlo, rhi = region.min(axis=0), region.max(axis=0)
        rest = order[pos:]
        near = (
            (bound[rest] <= far) & np.all(lo[rest] < rhi, axis=1) & np.all(hi[rest] > rlo, axis=1)
        )
        cut = False
        rn = _normals(region)
        for h in np.flatnonzero(near):
            i = int(rest[h])
            V = grown[i]
            if V.shape[0] < 3:
                continue
            nv = normals.get(i)
            if nv is None:
                nv = normals[i] = _normals(V)
            if _disjoint(region, V, 0.0, rn, nv):
                # Only obstacles reaching into the region cut it (IRIS's rule): a line for an
                # obstacle already outside would only throw free space away.
                continue
            n, c = _separating_line(a, b, V, i, tol)
            region = clip_halfplane(region, n, c)
            pos += int(h) + 1
            cut = True
            break
        if not cut:
            break
    return region


def _separating_line(
    a: FloatArray, b: FloatArray, V: FloatArray, i: int, tol: float
) -> tuple[FloatArray, float]:
    """The half-plane ``n . x <= c`` holding segment ``a b`` whose line supports the convex
    grown obstacle ``V`` (number ``i``, for the message) at its point nearest to the segment.

    Raises:
        PlanningError: the segment enters the obstacle.
    """
    # A path may run along an obstacle's edge (to round-off) but not into it.
    if not _disjoint(np.array([a, b]), V, tol):
        raise PlanningError(
            f"the path segment ({a[0]:.3f}, {a[1]:.3f}) -> ({b[0]:.3f}, {b[1]:.3f}) "
            f"enters grown obstacle {i}"
        )
    ps, po, dist = _nearest(a, b, V)
    if dist > tol:
        # IRIS's line (perpendicular to the nearest-point direction) or one of the obstacle's
        # edge lines, whichever keeps the segment's ends furthest away: near a corner the edge
        # line can tilt away from the segment where IRIS's line would run along it.
        n = (po - ps) / dist
        best = 2.0 * float(n @ po) - float(n @ a) - float(n @ b)
        for m in -_normals(V):
            cm = float(np.min(V @ m))
            da, db = cm - float(m @ a), cm - float(m @ b)
            if da >= -tol and db >= -tol and da + db > best:
                n, best = m, da + db
        return n, float(np.min(V @ n))
    else:
        nt = _touching_line(a, b, V, po, tol)
        if nt is None:
            raise PlanningError(
                f"the path segment ({a[0]:.3f}, {a[1]:.3f}) -> ({b[0]:.3f}, {b[1]:.3f}) "
                f"enters grown obstacle {i}"
            )
        n = nt
    c = float(n @ po)
    if np.min(V @ n) < c - tol:
        raise PlanningError(f"no separating line between a path segment and obstacle {i}")
    return n, c


def _normals(p: FloatArray) -> FloatArray:
    """Unit outward normals (k x 2) of the non-degenerate edges of the ccw polygon ``p``."""
    e = np.concatenate([p[1:], p[:1]]) - p
    ln = np.hypot(e[:, 0], e[:, 1])
    keep = ln > 0.0
    return np.column_stack([e[keep, 1], -e[keep, 0]]) / ln[keep, None]


def _disjoint(
    p: FloatArray,
    q: FloatArray,
    tol: float = 0.0,
    np_: FloatArray | None = None,
    nq: FloatArray | None = None,
) -> bool:
    """Whether the convex polygons (or segments) ``p`` and ``q`` have disjoint interiors: a
    separating axis among their edge normals (``np_``, ``nq`` if known), with an overlap of up
    to ``tol`` m allowed."""
    n = np.concatenate([_normals(p) if np_ is None else np_, _normals(q) if nq is None else nq])
    pp, qq = n @ p.T, n @ q.T
    sep = (pp.max(axis=1) <= qq.min(axis=1) + tol) | (qq.max(axis=1) <= pp.min(axis=1) + tol)
    return bool(sep.any())


def _overlap_area(p: FloatArray, q: FloatArray) -> float:
    """Area (m^2) of the intersection of two convex ccw polygons."""
    out = p
    k = q.shape[0]
    for i in range(k):
        e = q[(i + 1) % k] - q[i]
        ln = float(np.hypot(*e))
        if ln == 0.0:
            continue
        n = np.array([e[1], -e[0]]) / ln
        out = clip_halfplane(out, n, float(n @ q[i]))
        if out.shape[0] < 3:
            return 0.0
    pts = [(float(x), float(y)) for x, y in out]
    return abs(_area(pts))


def _split_near_obstacles(
    wp: FloatArray, polys: Sequence[FloatArray], lo: FloatArray, hi: FloatArray, gap: float
) -> list[tuple[FloatArray, FloatArray]]:
    """The path's segments, each split where it passes within ``gap`` m of a grown obstacle
    away from its ends (10-90 % of its length).

    A convex set holding the whole segment must then be thinner than that gap on the
    obstacle's side *all along* the segment, also where the next set takes over; split there,
    each part's set can tilt its line away from the obstacle (as at the path's corners).
    """
    out: list[tuple[FloatArray, FloatArray]] = []
    for a, b in itertools.pairwise(wp):
        smin, smax = np.minimum(a, b) - gap, np.maximum(a, b) + gap
        near = np.flatnonzero(np.all(lo <= smax, axis=1) & np.all(hi >= smin, axis=1))
        d = b - a
        dd = float(d @ d)
        ts: list[float] = []
        for i in near:
            V = polys[int(i)]
            if V.shape[0] < 3:
                continue
            ps, _, dist = _nearest(a, b, V)
            t = float((ps - a) @ d) / dd
            if dist <= gap and 0.1 < t < 0.9:
                ts.append(t)
        pts = [a, *(a + t * d for t in sorted(ts)), b]
        out.extend(itertools.pairwise(pts))
    return out


def feasible_sets_inflated(
    waypoints: ArrayLike,
    shrunk_field: tuple[float, float, float, float],
    grown: Sequence[ArrayLike],
    min_overlap: float = 1e-6,
    tol: float = 1e-9,
    split_gap: float = 0.03,
    min_width: float = 0.05,
    backend: str = "auto",
    grown_flat: tuple[FloatArray, NDArray[np.int32]] | None = None,
) -> list[ConvexPolygon]:
    """One large convex feasible set per segment of the ``waypoints`` polyline (start to goal).

    Segments passing within ``split_gap`` m of a grown obstacle away from their ends are first
    split there (one set per part). Each set is the rectangle ``shrunk_field`` = (xmin, ymin,
    xmax, ymax) cut, nearest obstacle first, by one supporting line of every grown obstacle
    (convex vertex arrays, m) that still reaches into it: the line perpendicular to the
    nearest-point direction or one of the obstacle's edge lines, whichever keeps the segment's
    ends furthest away; where the segment touches the obstacle at a corner, the supporting line
    at that corner turned furthest from the segment. A set thinner on average than
    ``min_width`` m (area / segment length) is replaced by the sets of the two halves of its
    segment (at most 3 times). So every set is convex, contains its whole
    segment, lies in the shrunk field and meets no grown obstacle's interior. Consecutive sets
    share the point between their segments; their overlap must have at least ``min_overlap``
    m^2 or the construction is refused.

    ``grown_flat``: ``grown`` already as one vertex array and int32 offsets (see
    :attr:`CSpace.grown_arrays <hierplan.planning.cspace.CSpace.grown_arrays>`), for the native
    kernel. ``backend``: ``"native"`` (the C kernel of :mod:`hierplan.planning.native`, the same
    construction decision for decision), ``"python"``, or ``"auto"`` (native when it loads).

    Raises:
        PlanningError: fewer than 2 waypoints, a segment entering a grown obstacle, a
            degenerate set, two consecutive sets overlapping by less than ``min_overlap``, an
            unknown backend, or ``backend="native"`` without the built library.
    """
    if backend not in ("auto", "native", "python"):
        raise PlanningError(f"unknown backend {backend!r} (have: auto, native, python)")
    wp = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
    if wp.shape[0] >= 2:
        d = np.hypot(*np.diff(wp, axis=0).T)
        wp = wp[np.concatenate([[True], d > 0.0])]
    if wp.shape[0] < 2:
        raise PlanningError("inflated feasible sets need a path of at least 2 distinct points")
    if backend == "native" or (backend == "auto" and native.available()):
        V, off = (
            grown_flat
            if grown_flat is not None
            else native.polygon_arrays(
                [np.asarray(g, dtype=np.float64).reshape(-1, 2) for g in grown]
            )
        )
        found = native.inflated_sets(
            wp, shrunk_field, V, off, min_overlap, tol, split_gap, min_width
        )
        return [ConvexPolygon(vertices=v, A=A, b=b) for v, A, b in found]
    x0, y0, x1, y1 = shrunk_field
    box = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)
    # The grown obstacles come ccw and convex (repeated vertices are harmless below).
    polys = [np.asarray(g, dtype=np.float64).reshape(-1, 2) for g in grown]
    polys = [p if p.shape[0] >= 3 else np.full((1, 2), math.inf) for p in polys]
    lo = np.array([p.min(axis=0) for p in polys]).reshape(-1, 2)
    hi = np.array([p.max(axis=0) for p in polys]).reshape(-1, 2)
    hulls: list[list[Point]] = []
    normals: dict[int, FloatArray] = {}
    # A first set around the start point alone: the robot starts with an arbitrary heading
    # and, unable to reverse, may need room around the start to turn that the first segment's
    # set (cut close to the start by an obstacle near the segment) does not give.
    pieces = [(wp[0], wp[0]), *_split_near_obstacles(wp, polys, lo, hi, split_gap)]
    todo = [(a, b, 0) for a, b in reversed(pieces)]
    while todo:
        a, b, depth = todo.pop()
        r = _segment_region(a, b, box, polys, lo, hi, tol, normals)
        h = _hull([(float(x), float(y)) for x, y in r])
        length = float(np.hypot(*(b - a)))
        area = abs(_area(h)) if len(h) >= 3 else 0.0
        if depth < 3 and length > 0.0 and area < min_width * length:
            # A thin strip: typically a segment touching obstacles on opposite sides at its
            # two ends (an S-bend), where both end lines run almost along the segment. Each
            # half is free at one end, so its set can open up there.
            m = 0.5 * (a + b)
            todo += [(m, b, depth + 1), (a, m, depth + 1)]
            continue
        if area <= 0.0:
            raise PlanningError(
                f"the inflated set of the path part ({a[0]:.3f}, {a[1]:.3f}) -> "
                f"({b[0]:.3f}, {b[1]:.3f}) degenerated"
            )
        hulls.append(h)
    arrs = [np.array(h) for h in hulls]
    for i in range(len(arrs) - 1):
        if _overlap_area(arrs[i], arrs[i + 1]) < min_overlap:
            raise PlanningError(
                f"inflated sets {i} and {i + 1} overlap by less than {min_overlap} m^2"
            )
    return _to_polygons(hulls)
