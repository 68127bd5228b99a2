"""A*, LPA* and D* Lite on a :class:`~hierplan.grid.graph.GridGraph`.

All three return optimal paths (lengths in cells: 1 per straight move, sqrt(2) per diagonal)
and count vertex expansions. They are written for CPython speed: per-node state lives in flat
lists indexed by node number, the open list is a ``heapq`` with lazy deletion (a popped entry
whose key no longer matches the node's stored key is stale and skipped), and neighbour loops
iterate the precomputed legal moves of a node.

* :func:`astar` - textbook A* with a closed set; ties on ``f`` go to the smaller ``h``.
* :class:`LPAStar` - Lifelong Planning A* (Koenig, Likhachev, Furcy): ``g``, ``rhs`` and the
  two-part key ``[min(g, rhs) + h; min(g, rhs)]``; after cells change only the affected
  vertices are updated. Searching from a fixed ``source`` towards a ``target``; when the target
  moves (a robot) the open list is re-keyed for the new heuristic.
* :class:`DStarLite` - D* Lite (Koenig, Likhachev): LPA* searching from the goal to the robot,
  with the key modifier ``km`` so the open list never needs re-keying when the robot moves.

Backends: every entry point takes ``backend="auto"|"native"|"python"``. ``native`` runs the
same algorithms in C (:mod:`hierplan.grid.native`, identical lengths and expansion counts);
``auto`` uses it when the library loads and these pure-Python versions otherwise.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

from hierplan.grid import native as _native
from hierplan.grid.errors import GridQueryError
from hierplan.grid.graph import GridGraph
from hierplan.grid.native import BACKENDS, NativeDStarLite, NativeLPAStar, resolve_backend

__all__ = [
    "ALGORITHMS",
    "BACKENDS",
    "DStarLite",
    "IncrementalSearch",
    "LPAStar",
    "SearchResult",
    "astar",
    "incremental_search",
    "resolve_backend",
    "shortest_path",
]

INF = math.inf
#: Absolute tolerance (cells) for key ties in LPA* / D* Lite termination.
_EPS = 1e-7

#: Algorithm names accepted by :func:`shortest_path`, the CLI and the exploration.
ALGORITHMS = ("astar", "lpastar", "dstar-lite")


@dataclass(frozen=True)
class SearchResult:
    """An optimal path (cells from start to goal, or None), its length (cells), expansions."""

    path: list[tuple[int, int]] | None
    length: float
    expansions: int

    @property
    def found(self) -> bool:
        """Whether a path exists."""
        return self.path is not None


def astar(
    graph: GridGraph, start: tuple[int, int], goal: tuple[int, int], backend: str = "auto"
) -> SearchResult:
    """A* from ``start`` to ``goal`` (cells ``(col, row)``) on the graph's current cells.

    Args:
        backend: "auto" (native when the library loads), "native" (C) or "python".

    Raises:
        GridQueryError: start or goal outside the grid, unknown backend.
        GridError: ``backend="native"`` and the native library is missing.
    """
    s = graph.node(start)
    t = graph.node(goal)
    use_native = resolve_backend(backend) == "native"
    if not graph._free[s] or not graph._free[t]:
        return SearchResult(None, INF, 0)
    if use_native:
        cells, length, exp_n = _native.native_astar(graph, s, t)
        return SearchResult(cells, length, exp_n)
    n = graph.size
    g = [INF] * n
    parent = [-1] * n
    closed = [False] * n
    rows, cols = graph.heuristic_tables(t)
    xs, ys = graph.xs, graph.ys
    moves, mask = graph.moves, graph.mask
    push, pop = heapq.heappush, heapq.heappop
    g[s] = 0.0
    h0 = rows[xs[s]][cols[ys[s]]]
    heap: list[tuple[float, float, int]] = [(h0, h0, s)]
    expansions = 0
    found = False
    while heap:
        _, _, u = pop(heap)
        if closed[u]:
            continue
        if u == t:
            found = True
            break
        closed[u] = True
        expansions += 1
        gu = g[u]
        for off, c in moves[mask[u]]:
            v = u + off
            gv = gu + c
            if gv < g[v]:
                g[v] = gv
                parent[v] = u
                hv = rows[xs[v]][cols[ys[v]]]
                push(heap, (gv + hv, hv, v))
    if not found:
        return SearchResult(None, INF, expansions)
    nodes = [t]
    while nodes[-1] != s:
        nodes.append(parent[nodes[-1]])
    nodes.reverse()
    return SearchResult(graph.path_cells(nodes), g[t], expansions)


class LPAStar:
    """Lifelong Planning A*: incremental shortest paths from ``source`` to ``target``.

    ``g`` and ``rhs`` are cost-to-source estimates (cells); ``rhs(s) = min over neighbours s'
    of c(s, s') + g(s')``. :meth:`compute` expands locally inconsistent vertices in key order
    until the target's cost is exact. After the grid changes, :meth:`update_nodes` repairs
    only the vertices whose moves changed.

    Open list: two heaps. Underconsistent vertices (``g < rhs``: a cost went up) are ordered
    by the usual key ``[k1; k2] = [min(g, rhs) + h; min(g, rhs)]``; overconsistent ones
    (``g > rhs``) by ``[k1; -k2]``, i.e. ties on ``k1`` go to the vertex nearer the target,
    like A*'s tie-break towards larger g. The smaller ``k1`` is expanded next (an
    underconsistent vertex first on a tie). The search stops when the target is consistent,
    no underconsistent key is <= ``g(target)`` and no overconsistent key is < ``g(target)``
    (each within :data:`_EPS`). That is enough for an exact ``g(target)`` and path: a wrong
    (too high) ``g(target)`` needs an overconsistent vertex on the optimal path with
    ``k1 <= g*(target) < g(target)``; a stale (too low) one is derived from an
    underconsistent vertex with ``k1 <= g(target)`` or an overconsistent one with
    ``k1 < g(target)`` (distinct path costs differ by far more than ``_EPS``). The classic
    single key ``[k1; k2]`` with "stop when the top key >= the target's key" must instead
    expand every vertex whose ``k1`` ties the optimum, from the source side first: on an open
    grid with the octile heuristic that is a whole parallelogram of cells per search.

    Args:
        graph: the search graph; its cells may change between calls (see :meth:`update_nodes`).
        source: the cell searched from (``rhs = 0``).
        target: the cell searched to (the heuristic points at it).

    Raises:
        GridQueryError: source or target outside the grid.
    """

    _uses_km = False
    #: Heap entries tolerated before stale ones are purged (also at least 2 per node).
    _compact_min = 4096

    def __init__(self, graph: GridGraph, source: tuple[int, int], target: tuple[int, int]) -> None:
        self.graph = graph
        n = graph.size
        self.source = graph.node(source)
        self.target = graph.node(target)
        self.g = [INF] * n
        self.rhs = [INF] * n
        self._k1 = [0.0] * n
        self._k2 = [0.0] * n
        #: 0 consistent (not open), 1 open underconsistent, 2 open overconsistent.
        self._cls = [0] * n
        #: Underconsistent entries ``(k1, k2, node)`` and overconsistent ``(k1, -k2, node)``;
        #: an entry is live when the node's class and stored key still match it.
        self._under: list[tuple[float, float, int]] = []
        self._over: list[tuple[float, float, int]] = []
        self.km = 0.0
        #: Total vertex expansions over every :meth:`compute` call.
        self.expansions = 0
        self._rows, self._cols = graph.heuristic_tables(self.target)
        self.rhs[self.source] = 0.0
        self._update_vertex(self.source)

    def _update_vertex(self, u: int) -> None:
        gu, ru = self.g[u], self.rhs[u]
        if gu != ru:
            m = gu if gu < ru else ru
            k1 = m + self._rows[self.graph.xs[u]][self._cols[self.graph.ys[u]]] + self.km
            self._k1[u] = k1
            self._k2[u] = m
            if gu < ru:
                self._cls[u] = 1
                heapq.heappush(self._under, (k1, m, u))
            else:
                self._cls[u] = 2
                heapq.heappush(self._over, (k1, -m, u))
        else:
            self._cls[u] = 0

    def _recompute_rhs(self, u: int) -> None:
        g = self.g
        best = INF
        for off, c in self.graph.moves[self.graph.mask[u]]:
            x = g[u + off] + c
            if x < best:
                best = x
        self.rhs[u] = best

    def _live(self, e: tuple[float, float, int], c: int) -> bool:
        u = e[2]
        k2 = e[1] if c == 1 else -e[1]
        return self._cls[u] == c and e[0] == self._k1[u] and k2 == self._k2[u]

    def _compact(self) -> None:
        """Drop stale heap entries once they dominate (a long-lived planner keeps adding)."""
        if len(self._under) + len(self._over) <= max(self._compact_min, 2 * self.graph.size):
            return
        self._under = [e for e in self._under if self._live(e, 1)]
        self._over = [e for e in self._over if self._live(e, 2)]
        heapq.heapify(self._under)
        heapq.heapify(self._over)

    def update_nodes(self, nodes: list[int]) -> None:
        """Repair the vertices whose moves changed (as returned by ``GridGraph.set_cells``)."""
        self._compact()
        for u in nodes:
            if u != self.source:
                self._recompute_rhs(u)
            self._update_vertex(u)

    def set_target(self, target: tuple[int, int]) -> None:
        """Move the target (the robot); the open list is re-keyed for the new heuristic.

        Raises:
            GridQueryError: the cell is outside the grid.
        """
        t = self.graph.node(target)
        if t == self.target:
            return
        self.target = t
        self._rows, self._cols = self.graph.heuristic_tables(t)
        cls = self._cls
        live = {u for _, _, u in self._under if cls[u]} | {u for _, _, u in self._over if cls[u]}
        self._under, self._over = [], []
        for u in live:
            self._update_vertex(u)

    def replan(self, target: tuple[int, int], nodes: list[int]) -> list[tuple[int, int]] | None:
        """Move the target, repair ``nodes``, search; the cells target -> source (None: no path)."""
        self.set_target(target)
        if nodes:
            self.update_nodes(nodes)
        self.compute()
        return self.path_cells_to_source()

    def compute(self) -> int:
        """Expand inconsistent vertices until the target's cost is exact; returns expansions."""
        g, rhs = self.g, self.rhs
        K1, K2, cls = self._k1, self._k2, self._cls
        under, over = self._under, self._over
        rows, cols = self._rows, self._cols
        graph = self.graph
        xs, ys, moves, mask = graph.xs, graph.ys, graph.moves, graph.mask
        push, pop = heapq.heappush, heapq.heappop
        km = self.km
        t, src = self.target, self.source
        exp = 0
        while True:
            # Drop stale entries (lazy deletion) until both tops are live.
            while under:
                e1, e2, w = under[0]
                if cls[w] == 1 and e1 == K1[w] and e2 == K2[w]:
                    break
                pop(under)
            while over:
                e1, e2, w = over[0]
                if cls[w] == 2 and e1 == K1[w] and -e2 == K2[w]:
                    break
                pop(over)
            gt = g[t]
            if (
                gt == rhs[t]
                and (not under or under[0][0] > gt + km + _EPS)
                and (not over or over[0][0] >= gt + km - _EPS)
            ):
                break  # the target's key is [g + km; g] (h = 0); see the class docstring
            if under and (not over or under[0][0] <= over[0][0] + _EPS):
                k1, _, u = pop(under)
                c = 1
            elif over:
                k1, _, u = pop(over)
                c = 2
            else:
                break
            gu, ru = g[u], rhs[u]
            mu = gu if gu < ru else ru
            n1 = mu + rows[xs[u]][cols[ys[u]]] + km
            if k1 < n1:  # the key grew (D* Lite: the robot moved): re-queue
                K1[u] = n1
                if c == 1:
                    push(under, (n1, mu, u))
                else:
                    push(over, (n1, -mu, u))
                continue
            exp += 1
            cls[u] = 0
            if gu > ru:  # overconsistent: settle g and relax the neighbours
                g[u] = ru
                for off, cost in moves[mask[u]]:
                    v = u + off
                    nv = ru + cost
                    if nv < rhs[v]:
                        rhs[v] = nv
                        gv = g[v]
                        if gv != nv:
                            mv = gv if gv < nv else nv
                            a = mv + rows[xs[v]][cols[ys[v]]] + km
                            K1[v], K2[v] = a, mv
                            if gv < nv:
                                cls[v] = 1
                                push(under, (a, mv, v))
                            else:
                                cls[v] = 2
                                push(over, (a, -mv, v))
                        else:
                            cls[v] = 0
            else:  # underconsistent: forget g and repair every vertex that relied on it
                g[u] = INF
                around = moves[mask[u]]
                for j in range(-1, len(around)):
                    if j < 0:
                        v, cost = u, 0.0
                    else:
                        off, cost = around[j]
                        v = u + off
                    if v != src and (v == u or rhs[v] == cost + gu):
                        best = INF
                        for off2, c2 in moves[mask[v]]:
                            x = g[v + off2] + c2
                            if x < best:
                                best = x
                        rhs[v] = best
                    gv, rv = g[v], rhs[v]
                    if gv != rv:
                        mv = gv if gv < rv else rv
                        a = mv + rows[xs[v]][cols[ys[v]]] + km
                        K1[v], K2[v] = a, mv
                        if gv < rv:
                            cls[v] = 1
                            push(under, (a, mv, v))
                        else:
                            cls[v] = 2
                            push(over, (a, -mv, v))
                    else:
                        cls[v] = 0
        self.expansions += exp
        return exp

    @property
    def cost(self) -> float:
        """Current cost (cells) between source and target (inf when unreachable)."""
        return self.g[self.target]

    def next_node(self, u: int) -> int:
        """Neighbour of ``u`` one step closer to the source (argmin of ``c + g``), or -1."""
        g = self.g
        best, arg = INF, -1
        for off, c in self.graph.moves[self.graph.mask[u]]:
            x = g[u + off] + c
            if x < best:
                best, arg = x, u + off
        return arg

    def path_cells_to_source(self) -> list[tuple[int, int]] | None:
        """Cells ``(col, row)`` from the target to the source (None: no path)."""
        nodes = self.path_to_source()
        return None if nodes is None else self.graph.path_cells(nodes)

    def path_to_source(self) -> list[int] | None:
        """Nodes from the target to the source along the current g values (None: no path)."""
        if self.g[self.target] == INF:
            return None
        g, moves, mask = self.g, self.graph.moves, self.graph.mask
        u, src = self.target, self.source
        nodes = [u]
        limit = self.graph.size
        while u != src:
            best, arg = INF, -1
            for off, c in moves[mask[u]]:
                x = g[u + off] + c
                if x < best:
                    best, arg = x, u + off
            if arg < 0 or len(nodes) > limit:
                return None
            u = arg
            nodes.append(u)
        return nodes


class DStarLite(LPAStar):
    """D* Lite: LPA* from the goal (source) to the robot (target) with the key modifier ``km``.

    When the robot moves, :meth:`set_target` adds ``h(old, new)`` to ``km`` instead of
    re-keying the open list; stale keys are fixed lazily in :meth:`compute`.

    Args:
        graph: the search graph.
        robot: the robot's cell (the search target).
        goal: the goal cell (the search source).
    """

    _uses_km = True

    def __init__(self, graph: GridGraph, robot: tuple[int, int], goal: tuple[int, int]) -> None:
        super().__init__(graph, source=goal, target=robot)

    def set_target(self, target: tuple[int, int]) -> None:
        """Move the robot to ``target``: ``km += h(last, target)``, no re-keying."""
        t = self.graph.node(target)
        if t == self.target:
            return
        self.km += self.graph.h(self.target, t)
        self.target = t
        self._rows, self._cols = self.graph.heuristic_tables(t)


#: An incremental search of either backend (same interface).
IncrementalSearch = LPAStar | NativeLPAStar


def incremental_search(
    algorithm: str,
    graph: GridGraph,
    robot: tuple[int, int],
    goal: tuple[int, int],
    backend: str = "auto",
) -> IncrementalSearch:
    """An LPA* ("lpastar") or D* Lite ("dstar-lite") search from ``goal`` towards ``robot``.

    Raises:
        GridQueryError: unknown algorithm or backend, a cell outside the grid.
        GridError: ``backend="native"`` and the native library is missing.
    """
    if algorithm not in ("lpastar", "dstar-lite"):
        raise GridQueryError(
            f"{algorithm!r} is not an incremental algorithm (choose lpastar or dstar-lite)"
        )
    native = resolve_backend(backend) == "native"
    if algorithm == "lpastar":
        if native:
            return NativeLPAStar(graph, source=goal, target=robot)
        return LPAStar(graph, source=goal, target=robot)
    if native:
        return NativeDStarLite(graph, robot=robot, goal=goal)
    return DStarLite(graph, robot=robot, goal=goal)


def shortest_path(
    graph: GridGraph,
    start: tuple[int, int],
    goal: tuple[int, int],
    algorithm: str = "astar",
    backend: str = "auto",
) -> SearchResult:
    """One optimal path with the named algorithm (see :data:`ALGORITHMS`), from scratch.

    Args:
        backend: "auto" (native when the library loads), "native" (C) or "python".

    Raises:
        GridQueryError: unknown algorithm or backend, or start/goal outside the grid.
        GridError: ``backend="native"`` and the native library is missing.
    """
    if algorithm == "astar":
        return astar(graph, start, goal, backend)
    if algorithm not in ALGORITHMS:
        raise GridQueryError(
            f"unknown algorithm {algorithm!r} (choose from {', '.join(ALGORITHMS)})"
        )
    s, t = graph.node(start), graph.node(goal)
    native = resolve_backend(backend) == "native"
    if not graph._free[s] or not graph._free[t]:
        return SearchResult(None, INF, 0)
    lpa: IncrementalSearch
    if algorithm == "lpastar":
        lpa = NativeLPAStar(graph, start, goal) if native else LPAStar(graph, start, goal)
        lpa.compute()
        nodes = lpa.path_to_source()
        if nodes is not None:
            nodes.reverse()
        cost = lpa.cost
        exp = lpa.expansions
    else:
        dsl: IncrementalSearch = (
            NativeDStarLite(graph, start, goal) if native else DStarLite(graph, start, goal)
        )
        dsl.compute()
        nodes = dsl.path_to_source()
        cost = dsl.cost
        exp = dsl.expansions
    if nodes is None:
        return SearchResult(None, INF, exp)
    return SearchResult(graph.path_cells(nodes), cost, exp)
