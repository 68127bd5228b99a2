"""Every published optimum (a spread of rows on each map) matched by A*, LPA* and D* Lite,
with both backends (the native C kernels and the pure-Python versions).

Tolerance: relative 1e-5. The .scen files print lengths with 6 significant digits, so a correct
length can differ from the printed value by at most 5e-6 relative; 1e-5 allows that and
nothing a wrong path could hide in (a path one move longer or a straight move swapped for a
diagonal differs by >= 0.41 cells).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from hierplan.grid import ALGORITHMS, GridGraph, read_map, read_scenarios, shortest_path

REL_TOL = 1e-5

#: Rows per map: the small maps densely, the 512 x 512 ones sparsely (long searches in Python).
ROWS = {
    "arena": 160,
    "den312d": 60,
    "16room_000": 12,
    "random512-10-0": 12,
    "maze512-1-0": 8,
}


@pytest.fixture(scope="module", params=sorted(ROWS))
def case(request: pytest.FixtureRequest, movingai: Path) -> tuple[str, GridGraph, list]:
    name = request.param
    grid = read_map(movingai / f"{name}.map")
    scen = read_scenarios(movingai / f"{name}.map.scen")
    picks = np.unique(np.linspace(0, len(scen) - 1, ROWS[name]).round().astype(int))
    # The longest rows (last buckets) of the 512 maps expand most of the map: keep the
    # spread but stop at the median bucket there so CI stays fast.
    if grid.width >= 512:
        picks = np.unique(np.linspace(0, len(scen) // 2, ROWS[name]).round().astype(int))
    return name, GridGraph(grid, connectivity=8), [scen[i] for i in picks]


@pytest.mark.parametrize("backend", ["python", "native"])
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_published_optima_match(
    case: tuple[str, GridGraph, list], algorithm: str, backend: str
) -> None:
    name, graph, rows = case
    for s in rows:
        res = shortest_path(graph, s.start, s.goal, algorithm, backend=backend)
        assert res.path is not None, f"{name} row {s.index}: no path"
        assert math.isclose(res.length, s.optimal, rel_tol=REL_TOL), (
            f"{name} row {s.index} ({algorithm}, {backend}): {res.length} vs published {s.optimal}"
        )
        # The path itself is legal and has the length reported.
        assert res.path[0] == s.start
        assert res.path[-1] == s.goal
        assert math.isclose(GridGraph.path_cost(res.path), res.length, rel_tol=1e-12)
        for a, b in itertools.pairwise(res.path):
            assert max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1
            assert graph.is_free(b)
            if a[0] != b[0] and a[1] != b[1]:
                assert graph.is_free((a[0], b[1]))
                assert graph.is_free((b[0], a[1]))
