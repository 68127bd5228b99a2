"""The native (C) kernels against the pure-Python searches, and the backend selection.

The C kernels mirror the Python code decision for decision (same open-list order, same tie
rules), so the two backends must agree on everything observable: path, length (exactly) and
expansion counts, for A*, LPA* and D* Lite, from scratch and after incremental repairs.
"""

from __future__ import annotations

import copy
import json
import math
import os
import pickle
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierplan.cli import main
from hierplan.grid import (
    ALGORITHMS,
    REPLAN_POLICIES,
    DStarLite,
    Explorer,
    GridError,
    GridGraph,
    GridQueryError,
    LPAStar,
    NativeDStarLite,
    NativeLPAStar,
    OccupancyGrid,
    explore,
    incremental_search,
    read_map,
    read_scenarios,
    resolve_backend,
    shortest_path,
)
from hierplan.grid import native as native_mod
from test.core.grid.conftest import small_grids


@settings(max_examples=200)
@given(
    blocked=small_grids(max_side=12),
    connectivity=st.sampled_from([4, 8]),
    heuristic=st.sampled_from([None, "euclidean", "zero", "octile"]),
    data=st.data(),
)
def test_backends_identical_from_scratch(
    blocked: np.ndarray, connectivity: int, heuristic: str | None, data: st.DataObject
) -> None:
    h, w = blocked.shape
    s = (data.draw(st.integers(0, w - 1)), data.draw(st.integers(0, h - 1)))
    t = (data.draw(st.integers(0, w - 1)), data.draw(st.integers(0, h - 1)))
    if data.draw(st.booleans(), label="free ends"):
        blocked[s[1], s[0]] = blocked[t[1], t[0]] = False
    g = GridGraph(blocked, connectivity, heuristic)
    for algorithm in ALGORITHMS:
        py = shortest_path(g, s, t, algorithm, backend="python")
        nat = shortest_path(g, s, t, algorithm, backend="native")
        assert nat.path == py.path, algorithm
        assert nat.length == py.length, algorithm  # bit-identical, not only within 1e-9
        assert nat.expansions == py.expansions, algorithm


@settings(max_examples=120)
@given(
    blocked=small_grids(max_side=10),
    connectivity=st.sampled_from([4, 8]),
    kind=st.sampled_from(["lpastar", "dstar-lite"]),
    data=st.data(),
)
def test_backends_identical_incremental(
    blocked: np.ndarray, connectivity: int, kind: str, data: st.DataObject
) -> None:
    """The same cell changes and robot moves give the same costs, paths and expansions."""
    h, w = blocked.shape
    cells = [(x, y) for y in range(h) for x in range(w)]
    robot = data.draw(st.sampled_from(cells), label="robot")
    goal = data.draw(st.sampled_from(cells), label="goal")
    blocked[robot[1], robot[0]] = blocked[goal[1], goal[0]] = False
    gp, gn = GridGraph(blocked, connectivity), GridGraph(blocked, connectivity)
    py = incremental_search(kind, gp, robot, goal, "python")
    nat = incremental_search(kind, gn, robot, goal, "native")
    assert isinstance(nat, NativeLPAStar)
    assert isinstance(py, LPAStar)
    assert py.compute() == nat.compute()
    for _ in range(data.draw(st.integers(1, 6), label="rounds")):
        change = data.draw(st.lists(st.sampled_from(cells), min_size=1, max_size=5), label="cells")
        change = [c for c in change if c not in (robot, goal)]
        block = data.draw(st.booleans(), label="block")
        nodes = gp.set_cells(change, blocked=block)
        assert gn.set_cells(change, blocked=block) == nodes
        assert gn.mask_array.tolist() == gn.mask  # the native view of the masks follows
        if data.draw(st.booleans(), label="move"):
            steps = [
                c
                for c in cells
                if max(abs(c[0] - robot[0]), abs(c[1] - robot[1])) <= 2 and gp.is_free(c)
            ]
            robot = data.draw(st.sampled_from(steps), label="new robot")
            py.set_target(robot)
            nat.set_target(robot)
            assert nat.km == py.km
        py.update_nodes(nodes)
        nat.update_nodes(nodes)
        assert py.compute() == nat.compute()
        assert nat.cost == py.cost
        assert nat.path_to_source() == py.path_to_source()
        assert nat.path_cells_to_source() == py.path_cells_to_source()
        assert nat.expansions == py.expansions
        u = gp.node(robot)
        assert nat.next_node(u) == py.next_node(u)


def test_backends_identical_on_movingai(movingai: Path) -> None:
    """Rows of a small and a 512 x 512 map: same lengths and expansions in both backends."""
    for name, rows in (("den312d", 8), ("random512-10-0", 3)):
        grid = read_map(movingai / f"{name}.map")
        scen = read_scenarios(movingai / f"{name}.map.scen")
        g = GridGraph(grid, 8)
        for i in np.linspace(0, len(scen) // 3, rows).round().astype(int):
            s = scen[i]
            for algorithm in ALGORITHMS:
                py = shortest_path(g, s.start, s.goal, algorithm, backend="python")
                nat = shortest_path(g, s.start, s.goal, algorithm, backend="native")
                assert nat.length == py.length
                assert math.isclose(nat.length, s.optimal, rel_tol=1e-5)
                assert (nat.path, nat.expansions) == (py.path, py.expansions), (name, i)


@pytest.mark.parametrize("replan", REPLAN_POLICIES)
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_exploration_identical_in_both_backends(algorithm: str, replan: str) -> None:
    rng = np.random.default_rng(7)
    blocked = rng.random((24, 30)) < 0.25
    blocked[0, 0] = blocked[23, 29] = False
    truth = OccupancyGrid(blocked)
    py, nat = (
        explore(
            truth,
            (0, 0),
            (29, 23),
            sensor_horizon=3,
            algorithm=algorithm,
            replan=replan,
            backend=backend,
        )
        for backend in ("python", "native")
    )
    assert (py.backend, nat.backend) == ("python", "native")
    assert nat.status == py.status
    assert nat.path == py.path
    assert (nat.replans, nat.expansions) == (py.replans, py.expansions)


def test_copied_graph_gets_its_own_native_view() -> None:
    g = GridGraph(np.zeros((3, 5), bool))
    assert shortest_path(g, (0, 1), (4, 1), backend="native").length == 4.0
    g2 = copy.deepcopy(g)
    g2.set_cells([(2, 0), (2, 1), (2, 2)], blocked=True)  # a wall in the copy only
    assert shortest_path(g2, (0, 1), (4, 1), backend="native").path is None
    assert shortest_path(g, (0, 1), (4, 1), backend="native").length == 4.0
    with pytest.raises(GridError, match="NativeDStarLite cannot be copied"):
        copy.deepcopy(incremental_search("dstar-lite", g, (0, 1), (4, 1), "native"))
    g3 = pickle.loads(pickle.dumps(g))
    assert g3.native_view is None
    assert shortest_path(g3, (0, 1), (4, 1), backend="native").length == 4.0


def test_auto_prefers_native_when_built() -> None:
    assert native_mod.available()
    assert resolve_backend("auto") == "native"
    g = GridGraph(np.zeros((4, 4), bool))
    assert isinstance(incremental_search("dstar-lite", g, (0, 0), (3, 3)), NativeDStarLite)
    assert isinstance(incremental_search("lpastar", g, (0, 0), (3, 3), "python"), LPAStar)
    assert type(incremental_search("dstar-lite", g, (0, 0), (3, 3), "python")) is DStarLite
    with pytest.raises(GridQueryError, match="not an incremental algorithm"):
        incremental_search("astar", g, (0, 0), (3, 3))


def test_missing_library(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """backend="native" without the library is a clear error; "auto" falls back to Python."""
    monkeypatch.setattr(native_mod, "LIBRARY_PATH", tmp_path / "missing" / "libgridsearch.so")
    assert not native_mod.available()
    assert resolve_backend("auto") == "python"
    g = GridGraph(np.zeros((5, 5), bool))
    with pytest.raises(GridError, match=r"library not found at .*missing.*scripts/setup\.sh"):
        shortest_path(g, (0, 0), (4, 4), "astar", backend="native")
    with pytest.raises(GridError, match="library not found"):
        shortest_path(g, (0, 0), (4, 4), "dstar-lite", backend="native")
    with pytest.raises(GridError, match="library not found"):
        Explorer(5, 5, (4, 4), (0, 0), algorithm="lpastar", backend="native")
    res = shortest_path(g, (0, 0), (4, 4), "dstar-lite", backend="auto")
    assert res.length == pytest.approx(4 * math.sqrt(2.0))
    assert explore(OccupancyGrid(np.zeros((5, 5), bool)), (0, 0), (4, 4)).backend == "python"


def test_broken_library(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    bad = tmp_path / "libgridsearch.so"
    bad.write_text("not a shared object\n")
    monkeypatch.setattr(native_mod, "LIBRARY_PATH", bad)
    with pytest.raises(GridError, match="does not load"):
        resolve_backend("native")
    assert resolve_backend("auto") == "python"


def test_stale_library(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """A library older than the C source beside it is refused (it would run old code)."""
    lib = tmp_path / "libgridsearch.so"
    lib.write_bytes(native_mod.LIBRARY_PATH.read_bytes())
    src = tmp_path / "gridsearch.c"
    src.write_text("/* edited */\n")
    t = lib.stat().st_mtime
    os.utime(src, (t + 10, t + 10))
    monkeypatch.setattr(native_mod, "LIBRARY_PATH", lib)
    with pytest.raises(GridError, match=r"older than gridsearch\.c"):
        resolve_backend("native")
    assert resolve_backend("auto") == "python"
    os.utime(src, (t - 10, t - 10))
    native_mod._cache.clear()  # forget the verdict on the stale copy
    assert resolve_backend("native") == "native"


def test_cli_backend_option(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    (tmp_path / "m.map").write_text("type octile\nheight 3\nwidth 4\nmap\n....\n.@@.\n....\n")
    (tmp_path / "m.scen").write_text("version 1\n0\tm.map\t4\t3\t0\t0\t3\t0\t3\n")
    out = tmp_path / "g.json"
    args = ["grid", str(tmp_path / "m.map"), str(tmp_path / "m.scen"), "--json", str(out)]
    assert main([*args, "--backend", "native", "--algorithm", "lpastar"]) == 0
    assert json.loads(out.read_text())["backend"] == "native"
    assert main([*args, "--backend", "python"]) == 0
    assert json.loads(out.read_text())["backend"] == "python"
    ex = ["explore", str(tmp_path / "m.map"), "--start", "0", "2", "--goal", "3", "0"]
    assert main([*ex, "--backend", "native", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["backend"] == "native"
    monkeypatch.setattr(native_mod, "LIBRARY_PATH", tmp_path / "nowhere.so")
    assert main([*args, "--backend", "native"]) == 2
    assert main([*ex, "--backend", "native"]) == 2
    assert main([*args, "--backend", "auto"]) == 0
    assert json.loads(out.read_text())["backend"] == "python"
