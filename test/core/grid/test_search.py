"""A*, LPA* and D* Lite: hand-checked cases and incremental repair equal to a fresh A*.

Every behavioural test runs on both backends (``python`` and the native C kernels).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierplan.grid import (
    ALGORITHMS,
    DIAG_COST,
    SQRT2,
    DStarLite,
    GridGraph,
    GridQueryError,
    OccupancyGrid,
    astar,
    incremental_search,
    shortest_path,
)
from test.core.grid.conftest import small_grids

BACKENDS = pytest.mark.parametrize("backend", ["python", "native"])


def _legal(graph: GridGraph, path: list[tuple[int, int]]) -> bool:
    """Every step is one legal move of the graph (free cells, no corner cutting)."""
    for a, b in itertools.pairwise(path):
        dx, dy = b[0] - a[0], b[1] - a[1]
        if max(abs(dx), abs(dy)) != 1 or not graph.is_free(b):
            return False
        if dx and dy:
            if graph.connectivity == 4:
                return False
            if not (graph.is_free((a[0], b[1])) and graph.is_free((b[0], a[1]))):
                return False
    return True


@BACKENDS
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_no_corner_cutting(algorithm: str, backend: str) -> None:
    # Row 0: ". @", row 1: ". .". The diagonal (0, 0) -> (1, 1) would cut the corner of the
    # blocked cell (1, 0), so the path goes round through (0, 1).
    blocked = np.array([[False, True], [False, False]])
    g = GridGraph(OccupancyGrid(blocked), connectivity=8)
    res = shortest_path(g, (0, 0), (1, 1), algorithm, backend)
    assert res.length == pytest.approx(2.0)
    assert res.path == [(0, 0), (0, 1), (1, 1)]


@BACKENDS
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_open_grid_lengths(algorithm: str, backend: str) -> None:
    g8 = GridGraph(np.zeros((6, 9), bool), connectivity=8)
    res8 = shortest_path(g8, (0, 0), (8, 5), algorithm, backend)
    assert res8.length == pytest.approx(3 + 5 * SQRT2)
    g4 = GridGraph(np.zeros((6, 9), bool), connectivity=4)
    res = shortest_path(g4, (0, 0), (8, 5), algorithm, backend)
    assert res.length == pytest.approx(13.0)
    assert _legal(g4, res.path or [])


@BACKENDS
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_unreachable_goal(algorithm: str, backend: str) -> None:
    blocked = np.zeros((5, 5), bool)
    blocked[:, 2] = True  # a wall splits the grid
    res = shortest_path(GridGraph(blocked), (0, 0), (4, 4), algorithm, backend)
    assert res.path is None
    assert res.length == math.inf
    assert not res.found


def test_bad_options_are_refused() -> None:
    with pytest.raises(GridQueryError, match="connectivity must be 4 or 8"):
        GridGraph(np.zeros((3, 3), bool), connectivity=6)
    with pytest.raises(GridQueryError, match="not admissible"):
        GridGraph(np.zeros((3, 3), bool), connectivity=8, heuristic="manhattan")
    with pytest.raises(GridQueryError, match="unknown heuristic"):
        GridGraph(np.zeros((3, 3), bool), heuristic="chebyshev")
    g = GridGraph(np.zeros((3, 3), bool))
    with pytest.raises(GridQueryError, match="outside the 3 x 3 grid"):
        astar(g, (0, 0), (3, 0))
    with pytest.raises(GridQueryError, match="outside the 3 x 3 grid"):
        astar(g, (0, 0), (3, 0), backend="native")
    with pytest.raises(GridQueryError, match="unknown algorithm"):
        shortest_path(g, (0, 0), (1, 1), "dijkstra")
    with pytest.raises(GridQueryError, match="unknown backend 'cuda'"):
        shortest_path(g, (0, 0), (1, 1), "astar", backend="cuda")


@BACKENDS
def test_expansions_are_counted(backend: str) -> None:
    g = GridGraph(np.zeros((1, 10), bool), connectivity=8)
    res = astar(g, (0, 0), (9, 0), backend)
    # A corridor: every cell before the goal is expanded exactly once.
    assert res.expansions == 9


@settings(max_examples=120)
@given(
    blocked=small_grids(),
    connectivity=st.sampled_from([4, 8]),
    heuristic=st.sampled_from([None, "euclidean", "zero"]),
    backend=st.sampled_from(["python", "native"]),
    data=st.data(),
)
def test_all_algorithms_agree(
    blocked: np.ndarray, connectivity: int, heuristic: str | None, backend: str, data: st.DataObject
) -> None:
    h, w = blocked.shape
    s = (data.draw(st.integers(0, w - 1)), data.draw(st.integers(0, h - 1)))
    t = (data.draw(st.integers(0, w - 1)), data.draw(st.integers(0, h - 1)))
    blocked[s[1], s[0]] = blocked[t[1], t[0]] = False
    g = GridGraph(blocked, connectivity, heuristic)
    ref = astar(g, s, t, backend)
    for algorithm in ("lpastar", "dstar-lite"):
        res = shortest_path(g, s, t, algorithm, backend)
        assert (res.path is None) == (ref.path is None)
        if ref.path is not None and res.path is not None:
            assert res.length == pytest.approx(ref.length, rel=1e-12)
            assert res.path[0] == s
            assert res.path[-1] == t
            assert _legal(g, res.path)
            assert GridGraph.path_cost(res.path) == pytest.approx(ref.length, rel=1e-12)


@BACKENDS
@settings(max_examples=150)
@given(
    blocked=small_grids(),
    connectivity=st.sampled_from([4, 8]),
    kind=st.sampled_from(["lpastar", "dstar-lite"]),
    data=st.data(),
)
def test_incremental_repair_equals_fresh_astar(
    blocked: np.ndarray, connectivity: int, kind: str, data: st.DataObject, backend: str
) -> None:
    """After random cell changes (and robot moves) the repaired search equals a fresh A*.

    The fresh A* always runs in pure Python: the reference is independent of the backend
    under test.
    """
    h, w = blocked.shape
    cells = [(x, y) for y in range(h) for x in range(w)]
    robot = data.draw(st.sampled_from(cells), label="robot")
    goal = data.draw(st.sampled_from(cells), label="goal")
    blocked[robot[1], robot[0]] = blocked[goal[1], goal[0]] = False
    g = GridGraph(blocked, connectivity)
    inc = incremental_search(kind, g, robot, goal, backend)
    inc.compute()
    for _ in range(data.draw(st.integers(1, 5), label="rounds")):
        change = data.draw(st.lists(st.sampled_from(cells), min_size=1, max_size=4), label="cells")
        change = [c for c in change if c not in (robot, goal)]
        block = data.draw(st.booleans(), label="block")
        nodes = g.set_cells(change, blocked=block)
        if data.draw(st.booleans(), label="move"):
            steps = [
                c
                for c in cells
                if max(abs(c[0] - robot[0]), abs(c[1] - robot[1])) <= 2 and g.is_free(c)
            ]
            robot = data.draw(st.sampled_from(steps), label="new robot")
            inc.set_target(robot)
        inc.update_nodes(nodes)
        inc.compute()
        ref = astar(g, robot, goal, backend="python")
        if ref.path is None:
            assert inc.cost == math.inf
            assert inc.path_to_source() is None
        else:
            assert inc.cost == pytest.approx(ref.length, rel=1e-12)
            nodes_path = inc.path_to_source()
            assert nodes_path is not None
            path = g.path_cells(nodes_path)
            assert path[0] == robot
            assert path[-1] == goal
            assert _legal(g, path)
            assert GridGraph.path_cost(path) == pytest.approx(ref.length, rel=1e-12)


def test_stale_heap_entries_are_purged(monkeypatch: pytest.MonkeyPatch) -> None:
    """A long-lived D* Lite (the node's planner) does not keep stale open-list entries."""
    g = GridGraph(np.zeros((6, 6), bool), 8)
    dsl = DStarLite(g, robot=(0, 0), goal=(5, 5))
    dsl.compute()
    u = g.node((3, 3))
    for k in range(200):  # re-key one vertex many times: 199 stale entries pile up
        dsl.rhs[u] = 100.0 - k
        dsl._update_vertex(u)
    assert len(dsl._under) + len(dsl._over) > 2 * g.size
    monkeypatch.setattr(DStarLite, "_compact_min", 0)
    dsl.rhs[u] = dsl.g[u]
    dsl._update_vertex(u)
    dsl.update_nodes([])
    assert len(dsl._under) + len(dsl._over) <= 2 * g.size
    assert all(dsl._cls[e[2]] == 1 for e in dsl._under)
    assert all(dsl._cls[e[2]] == 2 for e in dsl._over)
    dsl._recompute_rhs(u)
    dsl._update_vertex(u)
    dsl.compute()
    assert dsl.cost == pytest.approx(astar(g, (0, 0), (5, 5)).length)


@BACKENDS
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_ties_go_towards_the_target_on_an_open_grid(algorithm: str, backend: str) -> None:
    """On an empty grid every search expands little more than the path itself.

    Thousands of cells tie on f between (0, 0) and (59, 20). A* breaks ties towards the goal,
    LPA*/D* Lite (overconsistent open list ordered by [k1; -k2]) towards the target, and exact
    path costs (DIAG_COST) keep the tied keys exactly equal so the tie-breaks work. With the
    classic single [k1; k2] open list LPA*/D* Lite expanded 1,048 cells here.
    """
    g = GridGraph(np.zeros((40, 70), bool), connectivity=8)
    res = shortest_path(g, (0, 0), (59, 20), algorithm, backend)
    assert res.length == 39 + 20 * DIAG_COST
    assert res.expansions <= 61


def test_diagonal_cost_sums_are_exact() -> None:
    """DIAG_COST is sqrt(2) rounded up to a dyadic rational: sums do not depend on order."""
    assert 0 < DIAG_COST - SQRT2 < 2e-11
    costs = [1.0, DIAG_COST] * 500
    rng = np.random.default_rng(0)
    total = sum(costs)
    for _ in range(5):
        rng.shuffle(costs)
        assert sum(costs) == total == 500 + 500 * DIAG_COST
