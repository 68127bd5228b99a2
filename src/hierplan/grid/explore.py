"""Traversal of unknown terrain: sense a square horizon, step one cell, replan (paper Figs. 5, 6).

The robot starts knowing nothing and assumes every unknown cell is free (the free-space
assumption). At every step it senses each cell within ``sensor_horizon`` cells in x and in y
(a square of side ``2k + 1``), records newly seen obstacles in its learned map, replans when
that may have changed the optimal path (below), and moves one cell along the plan. Because the sensed square always
contains the robot's 8 neighbours, the next cell is known to be free when it is entered.

Replanning policy (:data:`REPLAN_POLICIES`, the same for every algorithm, so their costs
compare):

* ``"invalidated"`` (default): search at the start, and again only when the current plan is no
  longer known to be optimal: a newly sensed obstacle makes one of the plan's remaining moves
  illegal, a cell is found free again (costs may drop), or the robot left the plan. Under the
  free-space assumption the learned map only ever *adds* obstacles, so a plan whose moves are
  all still legal keeps its cost while every other path can only get longer: it is still
  optimal, and searching again would return an equally short path. This is the usual
  repeated-A* baseline (the robot follows its path until it is blocked), and the strongest
  honest one: A* is not made to search when nothing it needs has changed. The incremental
  searches collect the changed cells meanwhile and repair them all at the next search.
* ``"changed"``: search after every step whose sensing changed the learned map anywhere (the
  D* Lite paper's main loop), whether or not the plan was affected.
* ``"every"``: search after every step (sense, move one cell, replan: the loop as the
  paper's Figs. 5 and 6 and this project's issue describe it). Repeated A* then searches from
  scratch at every step even when nothing changed; an incremental search with nothing to
  repair only moves its start (D* Lite) or re-keys (LPA*). It shows what a per-step replanner
  pays, not how often A* needs to search.

``astar`` searches from scratch (forward, robot to goal) each time; ``lpastar`` and
``dstar-lite`` search from the goal towards the robot and repair only what changed (LPA*
re-keys its open list when the robot has moved, D* Lite adds ``h`` to its key modifier).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from hierplan.grid import native
from hierplan.grid.errors import GridError, GridQueryError
from hierplan.grid.graph import GridGraph
from hierplan.grid.occupancy import BoolArray, OccupancyGrid
from hierplan.grid.search import (
    ALGORITHMS,
    IncrementalSearch,
    astar,
    incremental_search,
    resolve_backend,
)

__all__ = ["REPLAN_POLICIES", "ExplorationResult", "Explorer", "LearnedMap", "explore"]

#: When a traverse searches again (see the module docstring).
REPLAN_POLICIES = ("invalidated", "changed", "every")


@dataclass
class LearnedMap:
    """What the robot knows: ``known[row, col]`` (ever sensed) and ``blocked[row, col]``."""

    known: BoolArray
    blocked: BoolArray

    @classmethod
    def empty(cls, width: int, height: int) -> LearnedMap:
        """Nothing known, every cell assumed free."""
        return cls(
            known=np.zeros((height, width), dtype=np.bool_),
            blocked=np.zeros((height, width), dtype=np.bool_),
        )


@dataclass
class ExplorationResult:
    """Outcome of a traverse.

    ``status`` is "reached", "unreachable" (the learned map proves no path exists) or
    "step_limit". ``path`` holds the cells walked (start first). ``replans`` counts searches
    after the first; ``expansions`` and ``time_ms`` cover every search (wall-clock planning
    time, sensing and map updates excluded).
    """

    status: str
    path: list[tuple[int, int]]
    replans: int
    expansions: int
    time_ms: float
    learned: LearnedMap
    algorithm: str
    sensor_horizon: int
    connectivity: int
    first_plan: list[tuple[int, int]] | None = None
    final_plan: list[tuple[int, int]] | None = None
    #: The search backend that ran: "native" or "python".
    backend: str = "python"
    #: The replanning policy (see :data:`REPLAN_POLICIES`).
    replan: str = "invalidated"
    #: CPU time (ms, this thread) of every search, beside the wall-clock ``time_ms``.
    cpu_ms: float = 0.0

    @property
    def length(self) -> float:
        """Length (cells) of the walked path."""
        return GridGraph.path_length(self.path)


class Explorer:
    """Incremental planner state for a robot on a partially known grid.

    Holds the learned map and the search state; :meth:`sense` adds observations and
    :meth:`plan` returns the current optimal path on the learned map (robot to goal).

    Args:
        width, height: grid size (cells).
        goal: the goal cell ``(col, row)``.
        robot: the robot's cell.
        connectivity: 4 or 8.
        algorithm: one of :data:`~hierplan.grid.search.ALGORITHMS`.
        heuristic: heuristic name (default octile for 8, manhattan for 4).
        learned: start from this learned map (kept and updated in place) instead of nothing.
        backend: "auto" (native C kernels when they load), "native" or "python".
        replan: "invalidated" (search only when the plan is no longer known to be optimal),
            "changed" (after every change of the learned map) or "every" (after every step);
            see the module docstring.

    Raises:
        GridQueryError: bad algorithm, backend, connectivity, heuristic, replanning policy or
            a cell outside the grid.
        GridError: ``backend="native"`` and the native library is missing.
    """

    def __init__(
        self,
        width: int,
        height: int,
        goal: tuple[int, int],
        robot: tuple[int, int],
        *,
        connectivity: int = 8,
        algorithm: str = "dstar-lite",
        heuristic: str | None = None,
        learned: LearnedMap | None = None,
        backend: str = "auto",
        replan: str = "invalidated",
    ) -> None:
        if replan not in REPLAN_POLICIES:
            raise GridQueryError(
                f"unknown replanning policy {replan!r} (choose from {', '.join(REPLAN_POLICIES)})"
            )
        self.replan = replan
        if algorithm not in ALGORITHMS:
            raise GridQueryError(
                f"unknown algorithm {algorithm!r} (choose from {', '.join(ALGORITHMS)})"
            )
        self.algorithm = algorithm
        #: The backend in use: "native" or "python".
        self.backend = resolve_backend(backend)
        if learned is not None and learned.blocked.shape != (height, width):
            raise GridQueryError(
                f"learned map is {learned.blocked.shape[1]} x {learned.blocked.shape[0]}, "
                f"expected {width} x {height}"
            )
        self.learned = learned if learned is not None else LearnedMap.empty(width, height)
        self.graph = GridGraph(self.learned.blocked, connectivity, heuristic)
        self.goal = (int(goal[0]), int(goal[1]))
        self.robot = (int(robot[0]), int(robot[1]))
        self.graph.node(self.goal)
        self.graph.node(self.robot)
        if self.backend == "native":
            # One-off setup (the kernels' view of the graph) outside the timed searches, for
            # A* as for the incremental searches (whose constructors do it).
            native.prepare(self.graph)
        self._inc: IncrementalSearch | None = None
        if algorithm != "astar":
            self._inc = incremental_search(
                algorithm, self.graph, self.robot, self.goal, self.backend
            )
        self._pending: list[int] = []
        self.expansions = 0
        self.searches = 0
        self.plan_time_s = 0.0
        #: CPU time of this thread in the searches (s); less disturbed by a loaded machine.
        self.plan_cpu_s = 0.0
        self._plan: list[tuple[int, int]] | None = None
        #: Node of each plan cell -> its index in the plan (for the invalidation test).
        self._plan_index: dict[int, int] = {}
        self._plan_nodes: list[int] = []
        self._plan_pos = 0
        self._dirty = True

    def sense(self, truth: BoolArray, center: tuple[int, int], horizon: int) -> int:
        """Observe every cell within ``horizon`` cells (square) of ``center`` in ``truth``.

        Returns how many cells of the learned map changed (new obstacles, or cells found free
        again when ``truth`` differs from an earlier observation).
        """
        h, w = truth.shape
        x, y = center
        x0, x1 = max(0, x - horizon), min(w, x + horizon + 1)
        y0, y1 = max(0, y - horizon), min(h, y + horizon + 1)
        self.learned.known[y0:y1, x0:x1] = True
        return self.observe(truth[y0:y1, x0:x1], (x0, y0))

    def observe(self, window: BoolArray, origin: tuple[int, int]) -> int:
        """Record an observed window (``window[row, col]`` blocked) whose corner is ``origin``."""
        x0, y0 = origin
        hh, ww = window.shape
        mine = self.learned.blocked[y0 : y0 + hh, x0 : x0 + ww]
        self.learned.known[y0 : y0 + hh, x0 : x0 + ww] = True
        diff = window != mine
        if not diff.any():
            return 0
        rows, cols = np.nonzero(diff)
        newly_blocked = [
            (x0 + int(c), y0 + int(r)) for r, c in zip(rows, cols, strict=True) if window[r, c]
        ]
        newly_free = [
            (x0 + int(c), y0 + int(r)) for r, c in zip(rows, cols, strict=True) if not window[r, c]
        ]
        mine[diff] = window[diff]
        if newly_blocked:
            changed = self.graph.set_cells(newly_blocked, blocked=True)
            self._pending.extend(changed)
            if self.replan == "changed" or self._breaks_plan(changed):
                self._dirty = True
        if newly_free:
            self._pending.extend(self.graph.set_cells(newly_free, blocked=False))
            self._dirty = True  # a cost may have dropped: the plan may no longer be optimal
        return len(rows)

    def _breaks_plan(self, changed: list[int]) -> bool:
        """Whether a remaining move of the plan starts at a node in ``changed`` and is illegal now.

        A move whose legality changed has both end nodes among ``changed`` (see
        ``GridGraph.set_cells``), so testing the move that leaves each changed plan node is
        enough.
        """
        if self._plan is None:
            return True
        index, nodes, pos = self._plan_index, self._plan_nodes, self._plan_pos
        graph = self.graph
        for n in changed:
            i = index.get(n)
            if i is None or i < pos or i + 1 >= len(nodes):
                continue
            k = graph.offsets.index(nodes[i + 1] - n)
            if not (graph.mask[n] >> k) & 1:
                return True
        return False

    def move_to(self, cell: tuple[int, int]) -> None:
        """The robot is now at ``cell`` (a neighbour along the plan, or anywhere)."""
        cell = (int(cell[0]), int(cell[1]))
        self.graph.node(cell)
        if self._plan is not None and self._plan_pos + 1 < len(self._plan):
            if self._plan[self._plan_pos + 1] == cell:
                self._plan_pos += 1
            elif cell != self.robot:
                self._dirty = True
        elif cell != self.robot:
            self._dirty = True
        self.robot = cell

    def plan(self) -> list[tuple[int, int]] | None:
        """Optimal path (cells, robot first, goal last) on the learned map, or None.

        Searches only when the learned map changed or the robot left the last plan (or always,
        with ``replan="every"``); otherwise returns the rest of the last plan.
        """
        if not self._dirty and self._plan is not None and self.replan != "every":
            return self._plan[self._plan_pos :]
        # Both kinds of search go straight to their one kernel call per replan (native
        # backend): the fixed cost per search is then about the same for all algorithms.
        t0 = time.perf_counter()
        c0 = time.thread_time()
        if self._inc is None:
            graph = self.graph
            s, t = graph.node(self.robot), graph.node(self.goal)
            if self.backend == "native" and graph._free[s] and graph._free[t]:
                path, _, exp = native.native_astar(graph, s, t)
            else:
                res = astar(graph, self.robot, self.goal, self.backend)
                path, exp = res.path, res.expansions
            self.expansions += exp
        else:
            inc = self._inc
            before = inc.expansions
            path = inc.replan(self.robot, self._pending)
            self._pending = []
            self.expansions += inc.expansions - before
        self.plan_cpu_s += time.thread_time() - c0
        self.plan_time_s += time.perf_counter() - t0
        self.searches += 1
        self._plan = path
        self._plan_pos = 0
        self._dirty = False
        if path is not None and self.replan == "invalidated":
            # Bookkeeping of the replanning policy, the same for every algorithm (untimed).
            self._plan_nodes = [self.graph.node(c) for c in path]
            self._plan_index = {n: i for i, n in enumerate(self._plan_nodes)}
        return path


def explore(
    truth: OccupancyGrid,
    start: tuple[int, int],
    goal: tuple[int, int],
    *,
    sensor_horizon: int = 10,
    connectivity: int = 8,
    algorithm: str = "dstar-lite",
    heuristic: str | None = None,
    max_steps: int | None = None,
    backend: str = "auto",
    replan: str = "invalidated",
) -> ExplorationResult:
    """Drive a robot from ``start`` to ``goal`` (cells) through ``truth``, unknown at first.

    Args:
        truth: the real grid, seen only through the sensor.
        start, goal: cells ``(col, row)``; the start must be free.
        sensor_horizon: k >= 1, the half-side (cells) of the square sensed around the robot.
        connectivity: 4 or 8.
        algorithm: "dstar-lite", "lpastar" or "astar" (from scratch at every replan).
        heuristic: heuristic name, default octile (8) or manhattan (4).
        max_steps: stop with status "step_limit" after this many moves (default: 4 x cells).
        backend: "auto" (native C kernels when they load), "native" or "python".
        replan: "invalidated" (default), "changed" or "every"; see :data:`REPLAN_POLICIES`.

    Raises:
        GridQueryError: start blocked or outside, goal outside, horizon < 1, bad options.
        GridError: ``backend="native"`` and the native library is missing.
    """
    if int(sensor_horizon) != sensor_horizon or sensor_horizon < 1:
        raise GridQueryError(f"sensor horizon must be an integer >= 1 cell, got {sensor_horizon}")
    k = int(sensor_horizon)
    s = truth.check_free(start, "start")
    if not truth.inside(goal):
        raise GridQueryError(
            f"goal cell ({goal[0]}, {goal[1]}) is outside the {truth.width} x {truth.height} grid"
        )
    g = (int(goal[0]), int(goal[1]))
    limit = 4 * truth.width * truth.height if max_steps is None else int(max_steps)
    ex = Explorer(
        truth.width,
        truth.height,
        g,
        s,
        connectivity=connectivity,
        algorithm=algorithm,
        heuristic=heuristic,
        backend=backend,
        replan=replan,
    )
    tb = truth.blocked
    ex.sense(tb, s, k)
    walked = [s]
    first: list[tuple[int, int]] | None = None
    plan: list[tuple[int, int]] | None = None
    status = "step_limit"
    steps = 0
    while True:
        if ex.robot == g:
            status = "reached"
            plan = [g]
            break
        plan = ex.plan()
        if first is None:
            first = None if plan is None else list(plan)
        if plan is None:
            status = "unreachable"
            break
        if steps >= limit:
            break
        nxt = plan[1]
        if tb[nxt[1], nxt[0]]:  # cannot happen: the 8 neighbours are always sensed
            raise GridError(f"internal error: the plan steps into blocked cell {nxt}")
        ex.move_to(nxt)
        walked.append(nxt)
        steps += 1
        ex.sense(tb, nxt, k)
    return ExplorationResult(
        status=status,
        path=walked,
        replans=max(0, ex.searches - 1),
        expansions=ex.expansions,
        time_ms=1e3 * ex.plan_time_s,
        cpu_ms=1e3 * ex.plan_cpu_s,
        learned=ex.learned,
        algorithm=algorithm,
        sensor_horizon=k,
        connectivity=connectivity,
        first_plan=first,
        final_plan=plan,
        backend=ex.backend,
        replan=replan,
    )
