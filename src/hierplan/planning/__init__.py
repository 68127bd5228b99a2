"""The global planner for a known map (paper Sec. III.A.1, III.B.1, Algorithm A).

Stages: :func:`build_cspace` grows each obstacle by the robot disc (outer polygonal
approximation) and shrinks the field; :func:`triangulate` triangulates the free region
(constrained Delaunay) with its adjacency graph; :func:`search_funnel` / :func:`search_centroid`
find a channel of triangles and a path through it; :func:`feasible_sets_for_channel` turns the
channel into overlapping convex feasible sets. :func:`plan_known` runs them all and returns a
:class:`GlobalPlan`. :func:`feasible_sets_along_path` serves planners that find the path
themselves (the unknown-map grid planner). Planners plug into the ROS node through
:mod:`hierplan.planning.registry`; :mod:`hierplan.planning.executive` decides when to plan and
what to publish (the ``global_planner`` node and offline loops drive it).
"""

from __future__ import annotations

from hierplan.planning.cspace import (
    DEFAULT_TOLERANCE,
    CSpace,
    build_cspace,
    circumscribed_polygon,
    grow_obstacles,
    segments_for_tolerance,
)
from hierplan.planning.errors import (
    CSpaceError,
    ExecutiveConfigError,
    InvalidObstaclesError,
    PathOutsideFreeSpaceError,
    PlannerNotFoundError,
    PlanningError,
    TriangulationError,
)
from hierplan.planning.executive import (
    FAILURE_STATUS,
    GlobalExecutive,
    GlobalExecutiveConfig,
    GlobalOutput,
    check_obstacles,
    grow_by_outline_bound,
)
from hierplan.planning.feasible import (
    feasible_sets_along_path,
    feasible_sets_for_channel,
    feasible_sets_inflated,
    path_channel,
)
from hierplan.planning.known import (
    METHODS,
    SET_METHODS,
    STATUS_INVALID_WORLD,
    STATUS_OK,
    STATUS_UNREACHABLE,
    GlobalPlan,
    PlanFailure,
    plan_known,
)
from hierplan.planning.registry import (
    GlobalPlanner,
    KnownPlanner,
    PlanRequest,
    available_planners,
    make_planner,
    register_planner,
)
from hierplan.planning.search import (
    SearchResult,
    channel_portals,
    funnel,
    polyline_length,
    search_centroid,
    search_funnel,
)
from hierplan.planning.triangulation import Triangulation, triangulate

__all__ = [
    "DEFAULT_TOLERANCE",
    "FAILURE_STATUS",
    "METHODS",
    "SET_METHODS",
    "STATUS_INVALID_WORLD",
    "STATUS_OK",
    "STATUS_UNREACHABLE",
    "CSpace",
    "CSpaceError",
    "ExecutiveConfigError",
    "GlobalExecutive",
    "GlobalExecutiveConfig",
    "GlobalOutput",
    "GlobalPlan",
    "GlobalPlanner",
    "InvalidObstaclesError",
    "KnownPlanner",
    "PathOutsideFreeSpaceError",
    "PlanFailure",
    "PlanRequest",
    "PlannerNotFoundError",
    "PlanningError",
    "SearchResult",
    "Triangulation",
    "TriangulationError",
    "available_planners",
    "build_cspace",
    "channel_portals",
    "check_obstacles",
    "circumscribed_polygon",
    "feasible_sets_along_path",
    "feasible_sets_for_channel",
    "feasible_sets_inflated",
    "funnel",
    "grow_by_outline_bound",
    "grow_obstacles",
    "make_planner",
    "path_channel",
    "plan_known",
    "polyline_length",
    "register_planner",
    "search_centroid",
    "search_funnel",
    "segments_for_tolerance",
    "triangulate",
]
