"""Channel search over the triangulation and the funnel (string-pulling) algorithm.

Two searches share one result type, :class:`SearchResult` (the channel of triangles, the
waypoints from start to goal and the path length, m):

- :func:`search_centroid` -- the paper's method (Sec. III.A.1): A* over triangle centroids,
  the start and goal in the cost and heuristic. Its waypoints run through the centroids and the
  midpoints of the shared edges, so every segment stays inside one triangle.
- :func:`search_funnel` -- triangulation A* in the spirit of Demyen and Buro's TA*: a search
  state is a triangle entered through one of its edges; ``g`` is a *lower bound* on the length
  of any path from the start to that edge through the channel so far (at least the straight
  distance from the start to the edge), ``h`` the distance from the edge to the goal, so
  ``f = g + h`` never overestimates the shortest path through the channel. Each time the goal
  triangle is reached the funnel algorithm gives the exact shortest path in that channel; the
  search goes on while some open state could still lead to a shorter one (``f`` below the best
  length found), so the result is the best channel it saw. Alternative channels into the same
  state are pruned by the length of a real path through them (a greedy string pull), which
  keeps the search small.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hierplan.planning.triangulation import Triangulation

__all__ = [
    "SearchResult",
    "channel_portals",
    "funnel",
    "polyline_length",
    "search_centroid",
    "search_funnel",
]

FloatArray = NDArray[np.float64]
Point = tuple[float, float]


@dataclass(frozen=True)
class SearchResult:
    """A channel and a path through it.

    Attributes:
        channel: triangle indices from the start's triangle to the goal's, each sharing an edge
            with the next.
        waypoints: (n, 2) path from start to goal, m.
        length: path length, m.
        expanded: search states expanded (for the benchmark).
    """

    channel: list[int]
    waypoints: FloatArray
    length: float
    expanded: int


def polyline_length(points: FloatArray) -> float:
    """Length (m) of a polyline given as (n, 2) points."""
    if points.shape[0] < 2:
        return 0.0
    d = np.diff(points, axis=0)
    return float(np.hypot(d[:, 0], d[:, 1]).sum())


def _shared_slot(tri: Triangulation, t: int, u: int) -> int:
    row = tri.neighbors[t]
    for k in range(3):
        if row[k] == u:
            return k
    raise ValueError(f"triangles {t} and {u} are not adjacent")


def channel_portals(tri: Triangulation, channel: Sequence[int]) -> list[tuple[Point, Point]]:
    """(left, right) endpoints of each shared edge along ``channel``, seen walking forward."""
    out: list[tuple[Point, Point]] = []
    pts = tri.points
    for t, u in itertools.pairwise(channel):
        k = _shared_slot(tri, t, u)
        a = tri.triangles[t, k]
        b = tri.triangles[t, (k + 1) % 3]
        # Edge a->b is ccw in t, so t lies on its left; walking out of t, b is on the left.
        out.append(((float(pts[b, 0]), float(pts[b, 1])), (float(pts[a, 0]), float(pts[a, 1]))))
    return out


def _area2(a: Point, b: Point, c: Point) -> float:
    """Twice the signed area of (a, b, c): > 0 when c is left of a->b."""
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def funnel(start: Point, goal: Point, portals: Sequence[tuple[Point, Point]]) -> FloatArray:
    """Shortest path from ``start`` to ``goal`` through the (left, right) portals, as (n, 2).

    The simple funnel algorithm: keep the apex and the two funnel sides; a portal end that
    crosses over the other side makes that side's point a new corner of the path.
    """
    ports: list[tuple[Point, Point]] = [(start, start), *portals, (goal, goal)]
    path: list[Point] = [start]
    apex = left = right = start
    apex_i = left_i = right_i = 0
    i = 1
    n = len(ports)
    while i < n:
        pl, pr = ports[i]
        # Tighten the right side.
        if _area2(apex, right, pr) >= 0.0:
            if apex == right or _area2(apex, left, pr) < 0.0:
                right, right_i = pr, i
            else:
                # Right crosses left: the left point is a corner.
                path.append(left)
                apex, apex_i = left, left_i
                left = right = apex
                left_i = right_i = apex_i
                i = apex_i + 1
                continue
        # Tighten the left side.
        if _area2(apex, left, pl) <= 0.0:
            if apex == left or _area2(apex, right, pl) > 0.0:
                left, left_i = pl, i
            else:
                path.append(right)
                apex, apex_i = right, right_i
                left = right = apex
                left_i = right_i = apex_i
                i = apex_i + 1
                continue
        i += 1
    if path[-1] != goal:
        path.append(goal)
    return np.asarray(path, dtype=np.float64)


def _seg_dist(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    ex, ey = bx - ax, by - ay
    ee = ex * ex + ey * ey
    t = 0.0 if ee == 0.0 else max(0.0, min(1.0, ((px - ax) * ex + (py - ay) * ey) / ee))
    return math.hypot(ax + t * ex - px, ay + t * ey - py)


def _edge_distances(tri: Triangulation, p: FloatArray) -> FloatArray:
    """(T, 3) distance from ``p`` to each triangle edge segment (vectorised)."""
    P = tri.points[tri.triangles]
    A = P
    B = np.roll(P, -1, axis=1)
    E = B - A
    ee = np.einsum("tki,tki->tk", E, E)
    t = np.clip(np.einsum("tki,tki->tk", p - A, E) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
    Q = A + t[..., None] * E - p
    return np.asarray(np.hypot(Q[..., 0], Q[..., 1]))


def search_centroid(
    tri: Triangulation, start: Point, goal: Point, t_start: int, t_goal: int
) -> SearchResult | None:
    """The paper's A* over triangle centroids; ``None`` when the goal triangle is unreachable."""
    C = tri.centroids
    gx, gy = goal
    if t_start == t_goal:
        wp = np.array([start, goal], dtype=np.float64)
        return SearchResult([t_start], wp, polyline_length(wp), 1)
    nbr = tri.neighbors.tolist()
    cx = C[:, 0].tolist()
    cy = C[:, 1].tolist()
    g0 = math.hypot(cx[t_start] - start[0], cy[t_start] - start[1])
    best: dict[int, float] = {t_start: g0}
    parent: dict[int, int] = {t_start: -1}
    heap = [(g0 + math.hypot(cx[t_start] - gx, cy[t_start] - gy), g0, t_start)]
    closed: set[int] = set()
    expanded = 0
    while heap:
        _, g, t = heapq.heappop(heap)
        if t in closed:
            continue
        closed.add(t)
        expanded += 1
        if t == t_goal:
            break
        for u in nbr[t]:
            if u < 0 or u in closed:
                continue
            g2 = g + math.hypot(cx[u] - cx[t], cy[u] - cy[t])
            if g2 < best.get(u, math.inf):
                best[u] = g2
                parent[u] = t
                heapq.heappush(heap, (g2 + math.hypot(cx[u] - gx, cy[u] - gy), g2, u))
    if t_goal not in closed:
        return None
    channel = [t_goal]
    while parent[channel[-1]] >= 0:
        channel.append(parent[channel[-1]])
    channel.reverse()
    pts: list[Point] = [start]
    for t, u in itertools.pairwise(channel):
        (lx, ly), (rx, ry) = channel_portals(tri, [t, u])[0]
        pts.append((cx[t], cy[t]))
        pts.append((0.5 * (lx + rx), 0.5 * (ly + ry)))
    pts.append((cx[t_goal], cy[t_goal]))
    pts.append(goal)
    wp = _dedupe(np.asarray(pts, dtype=np.float64))
    return SearchResult(channel, wp, polyline_length(wp), expanded)


def _dedupe(p: FloatArray) -> FloatArray:
    d = np.hypot(*np.diff(p, axis=0).T)
    keep = np.concatenate([[True], d > 0.0])
    return np.asarray(p[keep], dtype=np.float64)


class _Node:
    """A search state on a persistent linked list (the channel back to the start)."""

    __slots__ = ("gub", "parent", "t", "x", "y")

    def __init__(self, t: int, x: float, y: float, gub: float, parent: _Node | None) -> None:
        self.t = t
        self.x = x
        self.y = y
        self.gub = gub
        self.parent = parent

    def channel(self) -> list[int]:
        out: list[int] = []
        n: _Node | None = self
        while n is not None:
            out.append(n.t)
            n = n.parent
        out.reverse()
        return out


def search_funnel(
    tri: Triangulation,
    start: Point,
    goal: Point,
    t_start: int,
    t_goal: int,
    max_goal_evaluations: int = 64,
) -> SearchResult | None:
    """Triangulation A* with admissible bounds plus the funnel algorithm (module docstring).

    ``max_goal_evaluations`` caps how many channels reaching the goal are string-pulled before
    the best so far is returned. ``None`` when the goal triangle is unreachable.
    """
    if t_start == t_goal:
        wp = np.array([start, goal], dtype=np.float64)
        return SearchResult([t_start], wp, polyline_length(wp), 1)
    sx, sy = start
    gx, gy = goal
    # Lower bounds per directed edge, vectorised once: distance from start and to goal.
    ds = _edge_distances(tri, np.asarray(start, dtype=np.float64)).tolist()
    dg = _edge_distances(tri, np.asarray(goal, dtype=np.float64)).tolist()
    nbr = tri.neighbors.tolist()
    P = tri.points[tri.triangles]
    ax_ = P[..., 0].tolist()
    ay_ = P[..., 1].tolist()
    root = _Node(t_start, sx, sy, 0.0, None)
    heap: list[tuple[float, float, int, _Node]] = [(math.hypot(gx - sx, gy - sy), 0.0, 0, root)]
    best_ub: dict[tuple[int, int], float] = {}
    best_len = math.inf
    best_path: FloatArray | None = None
    best_channel: list[int] = []
    counter = 1
    expanded = 0
    evaluations = 0
    while heap:
        f, g, _, node = heapq.heappop(heap)
        if f >= best_len * (1.0 - 1e-12):
            break
        expanded += 1
        t = node.t
        if t == t_goal:
            channel = node.channel()
            path = funnel(start, goal, channel_portals(tri, channel))
            length = polyline_length(path)
            evaluations += 1
            if length < best_len:
                best_len, best_path, best_channel = length, path, channel
            if evaluations >= max_goal_evaluations:
                break
            continue
        parent_t = node.parent.t if node.parent is not None else -1
        row = nbr[t]
        axt, ayt = ax_[t], ay_[t]
        for k in range(3):
            u = row[k]
            if u < 0 or u == parent_t:
                continue
            # Greedy pull: the point of the exit edge closest to the current point.
            x0, y0 = axt[k], ayt[k]
            x1, y1 = axt[(k + 1) % 3], ayt[(k + 1) % 3]
            ex, ey = x1 - x0, y1 - y0
            ee = ex * ex + ey * ey
            s = max(0.0, min(1.0, ((node.x - x0) * ex + (node.y - y0) * ey) / ee))
            qx, qy = x0 + s * ex, y0 + s * ey
            gub = node.gub + math.hypot(qx - node.x, qy - node.y)
            key = (u, t)
            if gub >= best_ub.get(key, math.inf):
                continue
            best_ub[key] = gub
            glb = max(g, ds[t][k])
            f2 = max(f, glb + dg[t][k])
            heapq.heappush(heap, (f2, glb, counter, _Node(u, qx, qy, gub, node)))
            counter += 1
    if best_path is None:
        return None
    return SearchResult(best_channel, best_path, best_len, expanded)
