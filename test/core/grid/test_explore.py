"""Traversal of unknown terrain: legal steps only, reaching goals, proving unreachability."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierplan.grid import (
    ALGORITHMS,
    GridGraph,
    GridQueryError,
    OccupancyGrid,
    astar,
    explore,
    read_map,
    read_scenarios,
)
from test.core.grid.conftest import small_grids


def _check_walk(truth: OccupancyGrid, path: list[tuple[int, int]], connectivity: int) -> None:
    """Each step is one move into a free cell of the real grid, never cutting a corner."""
    b = truth.blocked
    for a, c in itertools.pairwise(path):
        dx, dy = c[0] - a[0], c[1] - a[1]
        assert max(abs(dx), abs(dy)) == 1
        assert not b[c[1], c[0]], f"stepped into blocked cell {c}"
        if dx and dy:
            assert connectivity == 8
            assert not b[a[1], c[0]], f"cut a corner {a} -> {c}"
            assert not b[c[1], a[0]], f"cut a corner {a} -> {c}"


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("connectivity", [4, 8])
def test_reaches_goal_on_arena(movingai: Path, algorithm: str, connectivity: int) -> None:
    truth = read_map(movingai / "arena.map")
    for s in read_scenarios(movingai / "arena.map.scen")[100::20]:
        r = explore(truth, s.start, s.goal, algorithm=algorithm, connectivity=connectivity)
        assert r.status == "reached"
        assert r.path[0] == s.start
        assert r.path[-1] == s.goal
        _check_walk(truth, r.path, connectivity)
        # The walk is never shorter than the optimum with full knowledge.
        best = astar(GridGraph(truth, connectivity), s.start, s.goal).length
        assert r.length >= best - 1e-9
        # What was learned is true: every learned obstacle is real and was sensed.
        assert not (r.learned.blocked & ~truth.blocked).any()
        assert not (r.learned.blocked & ~r.learned.known).any()


def test_full_knowledge_walks_the_optimum(movingai: Path) -> None:
    truth = read_map(movingai / "den312d.map")
    s = read_scenarios(movingai / "den312d.map.scen")[200]
    r = explore(truth, s.start, s.goal, sensor_horizon=max(truth.width, truth.height))
    assert r.status == "reached"
    assert r.replans == 0  # everything was seen from the start
    assert r.length == pytest.approx(s.optimal, rel=1e-5)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_unreachable_goal_is_reported(algorithm: str) -> None:
    blocked = np.zeros((20, 30), bool)
    blocked[5:10, 20] = blocked[5:10, 26] = True  # a closed box around the goal
    blocked[5, 20:27] = blocked[9, 20:27] = True
    truth = OccupancyGrid(blocked)
    r = explore(truth, (1, 1), (23, 7), sensor_horizon=3, algorithm=algorithm)
    assert r.status == "unreachable"
    assert r.final_plan is None
    _check_walk(truth, r.path, 8)
    # It gave up only once what it learned proves the box closed (the box's corner cells
    # are not needed for that: no diagonal move squeezes past two blocked sides).
    assert not astar(GridGraph(r.learned.blocked, 8), r.path[-1], (23, 7)).found
    assert not (r.learned.blocked & ~blocked).any()
    inner = blocked[5:10, 20:27].copy()
    inner[[0, 0, -1, -1], [0, -1, 0, -1]] = False
    assert (r.learned.blocked[5:10, 20:27] >= inner).all()


def test_blocked_goal_is_unreachable() -> None:
    blocked = np.zeros((8, 8), bool)
    blocked[6, 6] = True
    r = explore(OccupancyGrid(blocked), (0, 0), (6, 6), sensor_horizon=2)
    assert r.status == "unreachable"


def test_bad_requests() -> None:
    truth = OccupancyGrid(np.eye(5, dtype=bool))
    with pytest.raises(GridQueryError, match=r"start cell \(0, 0\) is blocked"):
        explore(truth, (0, 0), (4, 0))
    with pytest.raises(GridQueryError, match="goal cell"):
        explore(truth, (1, 0), (5, 0))
    with pytest.raises(GridQueryError, match="sensor horizon must be an integer >= 1"):
        explore(truth, (1, 0), (4, 0), sensor_horizon=0)
    with pytest.raises(GridQueryError, match="unknown algorithm"):
        explore(truth, (1, 0), (4, 0), algorithm="bug2")


def test_step_limit() -> None:
    r = explore(OccupancyGrid(np.zeros((5, 40), bool)), (0, 0), (39, 0), max_steps=5)
    assert r.status == "step_limit"
    assert len(r.path) == 6


@settings(max_examples=60)
@given(
    blocked=small_grids(max_side=12),
    connectivity=st.sampled_from([4, 8]),
    horizon=st.integers(1, 3),
    algorithm=st.sampled_from(ALGORITHMS),
    data=st.data(),
)
def test_walk_is_legal_and_status_is_right(
    blocked: np.ndarray, connectivity: int, horizon: int, algorithm: str, data: st.DataObject
) -> None:
    h, w = blocked.shape
    cells = [(x, y) for y in range(h) for x in range(w)]
    s = data.draw(st.sampled_from(cells))
    t = data.draw(st.sampled_from(cells))
    blocked[s[1], s[0]] = False
    truth = OccupancyGrid(blocked)
    r = explore(truth, s, t, sensor_horizon=horizon, connectivity=connectivity, algorithm=algorithm)
    _check_walk(truth, r.path, connectivity)
    reachable = astar(GridGraph(truth, connectivity), s, t).found
    assert r.status == ("reached" if reachable else "unreachable")


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_replanning_policies(algorithm: str) -> None:
    """Policy "invalidated" searches again only when the plan is blocked, "changed" at every
    change, "every" at every step."""
    blocked = np.zeros((6, 40), bool)
    blocked[4, 20] = True  # seen on the way, never on the straight plan along row 0
    blocked[0:2, 30] = True  # blocks the plan: a detour through row 2
    truth = OccupancyGrid(blocked)
    lazy = explore(truth, (0, 0), (39, 0), sensor_horizon=4, algorithm=algorithm)
    eager = explore(truth, (0, 0), (39, 0), sensor_horizon=4, algorithm=algorithm,
                    replan="changed")  # fmt: skip
    assert lazy.status == eager.status == "reached"
    assert (lazy.replan, eager.replan) == ("invalidated", "changed")
    assert lazy.replans == 1  # only the wall at x = 30 forces a new plan
    assert eager.replans == 2  # the off-path cell at (20, 4) triggers one more search
    assert lazy.length == pytest.approx(eager.length)
    _check_walk(truth, lazy.path, 8)
    # "every": one search per step (the first included), the same optimal walk.
    steady = explore(truth, (0, 0), (39, 0), sensor_horizon=4, algorithm=algorithm,
                     replan="every")  # fmt: skip
    assert steady.status == "reached"
    assert steady.replans == len(steady.path) - 2  # a search before each move, none at the goal
    assert steady.length == pytest.approx(lazy.length)
    _check_walk(truth, steady.path, 8)
    if algorithm == "astar":
        assert steady.expansions > eager.expansions  # from scratch at every step
    else:
        # With nothing to repair, a step costs an incremental search (almost) nothing.
        assert steady.expansions <= eager.expansions + len(steady.path)
    with pytest.raises(GridQueryError, match="unknown replanning policy"):
        explore(truth, (0, 0), (39, 0), replan="sometimes")
