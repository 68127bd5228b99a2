"""Grid planners for unknown terrain (paper Sec. III.A.2, Figs. 5, 6, 9).

Occupancy grids from Moving AI maps or from obstacle polygons (conservative rasterisation of
the robot-grown obstacles), A*, LPA* and D* Lite with vertex-expansion counts, a sensing and
replanning traverse of unknown terrain, Moving AI ``.map`` / ``.scen`` I/O, and the
``"unknown"`` global planner (registered in :mod:`hierplan.planning.registry` on import). Lengths are in
cells (1 straight, sqrt(2) diagonal) unless a :class:`GridFrame` converts them to metres.
"""

from __future__ import annotations

from hierplan.grid.errors import GridError, GridQueryError, MapFormatError, ScenarioFormatError
from hierplan.grid.explore import REPLAN_POLICIES, ExplorationResult, Explorer, LearnedMap, explore
from hierplan.grid.graph import DIAG_COST, HEURISTICS, SQRT2, GridGraph
from hierplan.grid.movingai import (
    Scenario,
    check_scenarios,
    parse_map,
    parse_scenarios,
    read_map,
    read_scenarios,
    write_map,
)
from hierplan.grid.native import BACKENDS, NativeDStarLite, NativeLPAStar
from hierplan.grid.occupancy import (
    GridFrame,
    OccupancyGrid,
    grid_from_world,
    rasterize_obstacles,
    rasterize_window,
)
from hierplan.grid.search import (
    ALGORITHMS,
    DStarLite,
    IncrementalSearch,
    LPAStar,
    SearchResult,
    astar,
    incremental_search,
    resolve_backend,
    shortest_path,
)
from hierplan.grid.unknown_planner import UnknownPlanner, UnknownPlannerConfigError

__all__ = [
    "ALGORITHMS",
    "BACKENDS",
    "DIAG_COST",
    "HEURISTICS",
    "REPLAN_POLICIES",
    "SQRT2",
    "DStarLite",
    "ExplorationResult",
    "Explorer",
    "GridError",
    "GridFrame",
    "GridGraph",
    "GridQueryError",
    "IncrementalSearch",
    "LPAStar",
    "LearnedMap",
    "MapFormatError",
    "NativeDStarLite",
    "NativeLPAStar",
    "OccupancyGrid",
    "Scenario",
    "ScenarioFormatError",
    "SearchResult",
    "UnknownPlanner",
    "UnknownPlannerConfigError",
    "astar",
    "check_scenarios",
    "explore",
    "grid_from_world",
    "incremental_search",
    "parse_map",
    "parse_scenarios",
    "rasterize_obstacles",
    "rasterize_window",
    "read_map",
    "read_scenarios",
    "resolve_backend",
    "shortest_path",
    "write_map",
]
