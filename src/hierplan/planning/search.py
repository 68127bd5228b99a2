"""Channel search over the triangulation and the funnel (string-pulling) algorithm.

Two searches share one result type, :class:`SearchResult` (the channel of triangles, the
waypoints from start to goal and the path length, m):

- :func:`search_centroid` -- the paper's method (Sec. III.A.1): A* over triangle centroids,
  the start and goal in the cost and heuristic. Its waypoints run through the centroids and the
  midpoints of the shared edges, so every segment stays inside one triangle.
- :func:`search_funnel` -- triangulation A* in the spirit of Demyen and Buro's TA*: a search
  state is a triangle entered through one of its edges, costed by the length of a real path
  through its channel (a greedy string pull) with the straight-line distance to the goal as an
  admissible, consistent heuristic. Each time the goal triangle is reached the funnel algorithm
  gives the exact shortest path in that channel; the search goes on while some open state could
  still beat the best exact length. With ``certify=True`` it orders states by lower bounds
  instead (TA*'s admissible bounds) and stops only when no open state can beat the best.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hierplan.planning import native
from hierplan.planning.errors import PlanningError
from hierplan.planning.triangulation import Triangulation

__all__ = [
    "CERTIFY_MAX_TRIANGLES",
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


def channel_portals(tri: Triangulation, channel: Sequence[int]) -> list[tuple[Point, Point]]:
    """(left, right) endpoints of each shared edge along ``channel``, seen walking forward."""
    out: list[tuple[Point, Point]] = []
    lists = tri.as_lists
    nbr, xs, ys = lists.neighbors, lists.xs, lists.ys
    for t, u in itertools.pairwise(channel):
        row = nbr[t]
        if u not in row:
            raise ValueError(f"triangles {t} and {u} are not adjacent")
        k = row.index(u)
        k1 = k + 1 if k < 2 else 0
        # Edge k -> k+1 is ccw in t, so t lies on its left; walking out of t, k+1 is on the left.
        out.append(((xs[t][k1], ys[t][k1]), (xs[t][k], ys[t][k])))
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
    nbr = tri.as_lists.neighbors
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


#: Up to this many triangles the default funnel search certifies its channel (TA* bounds).
CERTIFY_MAX_TRIANGLES = 1000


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
    certify: bool | None = None,
    max_goal_evaluations: int = 64,
    heuristic_weight: float = 1.2,
    backend: str = "auto",
) -> SearchResult | None:
    """Triangulation A* plus the funnel algorithm (see the module docstring).

    Every search state carries two numbers: ``g_ub``, the length of a real path from the start
    to its entry edge through its channel (greedy string pull: each step goes straight to the
    nearest point of the next edge, which stays inside the convex triangle), and ``g_lb``, a
    lower bound on any such path (the distance from the start to the edge, never decreasing
    along the channel). ``h`` is the straight-line distance to the goal, admissible and
    consistent for both.

    - default: states are expanded in order of ``g_ub + h`` (A* on the pulled-path lengths, so
      it finds the channel whose greedy path is shortest); every channel reaching the goal
      is string-pulled exactly, and the search stops when no open state's ``g_ub + h`` is below
      the best exact length.
      With ``heuristic_weight`` w > 1 the order is ``g_ub + w h`` (weighted A*): far fewer
      expansions on large maps, the pulled path within a factor w of the best one.
    - ``certify=True``: states are expanded in order of the lower bound ``g_lb + h`` and the
      search stops only when no open state could lead to a shorter path through any channel
      (TA*'s stopping rule), at a much higher cost. Only the pruning of a channel that reaches
      a state with a longer pulled path than another can still hide a better channel; the
      benchmark finds the result within 1.5 % of the visibility-graph optimum.
    - ``certify=None`` (default): certify on triangulations of up to
      :data:`CERTIFY_MAX_TRIANGLES` triangles, where it costs a millisecond or two, else the
      weighted search.

    ``max_goal_evaluations`` caps how many goal-reaching channels are string-pulled. Returns
    ``None`` when the goal triangle is unreachable.

    ``backend``: ``"native"`` (the C kernel of :mod:`hierplan.planning.native`, the same search
    decision for decision), ``"python"``, or ``"auto"`` (native when it loads).

    Raises:
        PlanningError: an unknown backend, or ``"native"`` without the built library.
    """
    if backend not in ("auto", "native", "python"):
        raise PlanningError(f"unknown backend {backend!r} (have: auto, native, python)")
    if t_start == t_goal:
        wp = np.array([start, goal], dtype=np.float64)
        return SearchResult([t_start], wp, polyline_length(wp), 1)
    if certify is None:
        certify = len(tri) <= CERTIFY_MAX_TRIANGLES
    if backend == "native" or (backend == "auto" and native.available()):
        P, N = tri.native_arrays
        found = native.search_funnel(
            P, N, start, goal, t_start, t_goal, certify, max_goal_evaluations, heuristic_weight
        )
        if found is None:
            return None
        return SearchResult(*found)
    sx, sy = start
    gx, gy = goal
    ds = _edge_distances(tri, np.asarray(start, dtype=np.float64)).tolist() if certify else None
    dg = _edge_distances(tri, np.asarray(goal, dtype=np.float64)).tolist() if certify else None
    lists = tri.as_lists
    nbr, ax_, ay_ = lists.neighbors, lists.xs, lists.ys
    hypot = math.hypot
    wh = float(heuristic_weight)
    root = _Node(t_start, sx, sy, 0.0, None)
    h0 = hypot(gx - sx, gy - sy)
    heap: list[tuple[float, float, int, _Node]] = [(h0, 0.0, 0, root)]
    best_ub: dict[tuple[int, int], float] = {}
    best_len = math.inf
    best_path: FloatArray | None = None
    best_channel: list[int] = []
    counter = 1
    expanded = 0
    evaluations = 0
    push = heapq.heappush
    pop = heapq.heappop
    while heap:
        f, glb, _, node = pop(heap)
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
        nx, ny, ngub = node.x, node.y, node.gub
        for k in range(3):
            u = row[k]
            if u < 0 or u == parent_t:
                continue
            # Greedy pull: the point of the exit edge closest to the current point.
            x0, y0 = axt[k], ayt[k]
            k1 = k + 1 if k < 2 else 0
            ex, ey = axt[k1] - x0, ayt[k1] - y0
            s_ = ((nx - x0) * ex + (ny - y0) * ey) / (ex * ex + ey * ey)
            s_ = 0.0 if s_ < 0.0 else (1.0 if s_ > 1.0 else s_)
            qx, qy = x0 + s_ * ex, y0 + s_ * ey
            gub = ngub + hypot(qx - nx, qy - ny)
            key = (u, t)
            if gub >= best_ub.get(key, math.inf):
                continue
            best_ub[key] = gub
            if ds is not None and dg is not None:
                glb2 = max(glb, ds[t][k])
                f2 = max(f, glb2 + dg[t][k])
            else:
                glb2 = 0.0
                f2 = gub + wh * hypot(gx - qx, gy - qy)
            push(heap, (f2, glb2, counter, _Node(u, qx, qy, gub, node)))
            counter += 1
    if best_path is None:
        return None
    return SearchResult(best_channel, best_path, best_len, expanded)
