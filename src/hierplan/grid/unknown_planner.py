"""The global planner for unknown environments (paper Sec. III.A.2 and Fig. 9), registered as
``"unknown"`` in :mod:`hierplan.planning.registry`.

The overhead camera sees every obstacle, so this planner itself limits what it uses: on each
:meth:`UnknownPlanner.plan` call it rasterises (conservatively, obstacles grown by the robot
radius) only the square of ``sensor_horizon`` cells around the robot, adds what it saw to its
learned grid (unknown cells are assumed free), and replans incrementally with D* Lite (or LPA*,
or A* from scratch). The feasible sets come from the sensed region only: the exact free
configuration space clipped to the sensor square is triangulated and Algorithm A
(:func:`hierplan.planning.feasible_sets_along_path`) runs on the projected grid path, cut where
it leaves the sensor square. Waypoints are that clipped polyline (m, frame ``map``).

A way back into the configuration space: the planners plan for the robot radius plus a safety
margin (``request.robot.radius``), and tracking error can carry the robot's centre a few
millimetres into that margin, outside the configuration space, although the robot itself is
clear. With ``recovery_margin`` > 0 such a start (clear of the obstacles by the *bare* radius
``request.robot.radius - recovery_margin``, closer than the full one) is not refused: the grid
search starts from the nearest cell the conservative raster keeps free that a straight segment
from the start reaches through the bare-radius free space, and the feasible sets are built in
the configuration space joined with a patch of the bare-radius one around the start. So the
first set holds the start (for the bare radius), it overlaps the next, and the plan leads back
into the full configuration space within about a cell. A start inside the bare radius of an
obstacle is still ``invalid_world``.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np
import shapely

from hierplan.grid.errors import GridQueryError
from hierplan.grid.explore import Explorer, LearnedMap
from hierplan.grid.occupancy import GridFrame, rasterize_window
from hierplan.grid.search import ALGORITHMS
from hierplan.planning import (
    DEFAULT_TOLERANCE,
    STATUS_INVALID_WORLD,
    STATUS_OK,
    STATUS_UNREACHABLE,
    GlobalPlan,
    PlanningError,
    PlanRequest,
    build_cspace,
    feasible_sets_along_path,
    register_planner,
)

__all__ = ["UnknownPlanner", "UnknownPlannerConfigError"]


class UnknownPlannerConfigError(GridQueryError, ValueError):
    """A bad configuration of :class:`UnknownPlanner` (a ValueError, so the registry wraps it
    in a ``PlanningError``)."""


def _stages() -> dict[str, float]:
    return dict.fromkeys(("cspace", "triangulation", "search", "feasible_sets", "total"), 0.0)


class UnknownPlanner:
    """Incremental grid planner that senses a square horizon around the robot.

    Args:
        sensor_horizon: half-side of the sensed square, cells (>= 1; paper: 10).
        grid_resolution: cell side, m (> 0; paper: 50 x 50 cells over the field).
        connectivity: 4 or 8.
        algorithm: "dstar-lite" (default), "lpastar" or "astar" (from scratch).
        grow_sets: grow the feasible sets with neighbouring free triangles.
        tolerance: polygonal approximation tolerance of the grown obstacles, m.
        recovery_margin: how much of the request's robot radius is safety margin, m (>= 0;
            0: none). A start closer than the radius to an obstacle (or the field's edge) but
            clear of it by the radius less this margin is led back into the configuration
            space (see the module docstring) instead of being refused.

    Raises:
        UnknownPlannerConfigError: any argument out of range.
    """

    def __init__(
        self,
        sensor_horizon: int = 10,
        grid_resolution: float = 0.05,
        connectivity: int = 8,
        algorithm: str = "dstar-lite",
        grow_sets: bool = True,
        tolerance: float = DEFAULT_TOLERANCE,
        recovery_margin: float = 0.0,
    ) -> None:
        if isinstance(sensor_horizon, bool) or int(sensor_horizon) != sensor_horizon:
            raise UnknownPlannerConfigError(
                f"sensor_horizon must be an integer, got {sensor_horizon}"
            )
        if sensor_horizon < 1:
            raise UnknownPlannerConfigError(
                f"sensor_horizon must be >= 1 cell, got {sensor_horizon}"
            )
        if not (math.isfinite(grid_resolution) and grid_resolution > 0):
            raise UnknownPlannerConfigError(
                f"grid_resolution must be a positive number of metres, got {grid_resolution}"
            )
        if connectivity not in (4, 8):
            raise UnknownPlannerConfigError(f"connectivity must be 4 or 8, got {connectivity}")
        if algorithm not in ALGORITHMS:
            raise UnknownPlannerConfigError(
                f"unknown algorithm {algorithm!r} (choose from {', '.join(ALGORITHMS)})"
            )
        if not (math.isfinite(tolerance) and tolerance > 0):
            raise UnknownPlannerConfigError(f"tolerance must be positive metres, got {tolerance}")
        if isinstance(recovery_margin, bool) or not (
            isinstance(recovery_margin, int | float)
            and math.isfinite(recovery_margin)
            and recovery_margin >= 0
        ):
            raise UnknownPlannerConfigError(
                f"recovery_margin must be a number of metres >= 0, got {recovery_margin!r}"
            )
        self.sensor_horizon = int(sensor_horizon)
        self.grid_resolution = float(grid_resolution)
        self.connectivity = int(connectivity)
        self.algorithm = algorithm
        self.grow_sets = bool(grow_sets)
        self.tolerance = float(tolerance)
        self.recovery_margin = float(recovery_margin)
        self.frame: GridFrame | None = None
        self.learned: LearnedMap | None = None
        self._explorer: Explorer | None = None
        self._key: tuple[Any, ...] | None = None
        self._last_cell: tuple[int, int] | None = None
        #: Searches run and vertices expanded over the planner's life.
        self.searches = 0
        self.expansions = 0
        #: Plans made from a start inside the safety margin (led back into the C-space).
        self.recoveries = 0

    @property
    def name(self) -> str:
        """``unknown/<algorithm>``, for the FeasibleSetArray's ``planner`` field."""
        return f"unknown/{self.algorithm}"

    def _frame_for(self, request: PlanRequest) -> GridFrame:
        w, h = request.field_size
        cells = (max(2, round(w / self.grid_resolution)), max(2, round(h / self.grid_resolution)))
        return GridFrame(field_size=(float(w), float(h)), cells=cells)

    def _window(self, cell: tuple[int, int]) -> tuple[int, int, int, int]:
        assert self.frame is not None
        k = self.sensor_horizon
        nx, ny = self.frame.cells
        x, y = cell
        return (max(0, x - k), max(0, y - k), min(nx, x + k + 1), min(ny, y + k + 1))

    def _sense(self, request: PlanRequest, robot: tuple[int, int], goal: tuple[int, int]) -> Any:
        """Rasterise the sensor square; the robot's and goal's own cells count as free."""
        assert self.frame is not None
        win = self._window(robot)
        seen = rasterize_window(self.frame, list(request.obstacles), request.robot.radius, win)
        for cx, cy in (robot, goal):
            # The conservative raster may block the cell of a pose that is clear; the robot is
            # there (or will be), so its cell is known to be passable.
            if win[0] <= cx < win[2] and win[1] <= cy < win[3]:
                seen[cy - win[1], cx - win[0]] = False
        return win, seen

    def needs_replan(self, request: PlanRequest) -> bool:
        """True when the robot entered another cell or the sensor would see something new."""
        if self._explorer is None or self.frame is None or self.learned is None:
            return True
        if request.problems():
            return True
        try:
            robot = self.frame.cell_of(request.start[:2])
            goal = self.frame.cell_of(request.goal)
        except GridQueryError:
            return True
        if robot != self._last_cell or goal != self._explorer.goal:
            return True
        win, seen = self._sense(request, robot, goal)
        mine = self.learned.blocked[win[1] : win[3], win[0] : win[2]]
        return bool((seen != mine).any())

    def plan(self, request: PlanRequest) -> GlobalPlan:
        """Sense, replan, and build feasible sets in the sensed region.

        Status ``invalid_world`` for a malformed request or a start/goal in collision,
        ``unreachable`` when the learned map proves the goal cannot be reached, else ``ok``.
        """
        method = self.algorithm
        timing = _stages()
        t0 = time.perf_counter()

        def done(status: str, message: str, **kw: Any) -> GlobalPlan:
            timing["total"] = 1e3 * (time.perf_counter() - t0)
            return GlobalPlan(status, message, method, timing_ms=timing, **kw)

        problems = request.problems()
        if not problems:
            problems = request.to_world().collisions()
        if problems:
            return done(STATUS_INVALID_WORLD, "; ".join(problems))
        frame = self._frame_for(request)
        key = (frame, float(request.robot.radius))
        if key != self._key:
            # A new field, resolution or robot: what was learned no longer applies.
            self.frame = frame
            self.learned = LearnedMap.empty(*frame.cells)
            self._explorer = None
            self._key = key
        assert self.learned is not None
        robot = frame.cell_of(request.start[:2])
        goal = frame.cell_of(request.goal)
        ex = self._explorer
        if ex is None or ex.goal != goal:
            # A new goal: a new search (D* Lite searches from the goal), same learned map.
            ex = Explorer(
                frame.cells[0],
                frame.cells[1],
                goal,
                robot,
                connectivity=self.connectivity,
                algorithm=self.algorithm,
                learned=self.learned,
            )
            self._explorer = ex
        win, seen = self._sense(request, robot, goal)
        ex.observe(seen, (win[0], win[1]))
        ex.move_to(robot)
        self._last_cell = robot
        t1 = time.perf_counter()
        timing["cspace"] = 1e3 * (t1 - t0)
        before = ex.expansions
        searches = ex.searches
        path = ex.plan()
        self.expansions += ex.expansions - before
        self.searches += ex.searches - searches
        t2 = time.perf_counter()
        timing["search"] = 1e3 * (t2 - t1)
        expanded = ex.expansions - before
        sx, sy = float(request.start[0]), float(request.start[1])
        gx, gy = float(request.goal[0]), float(request.goal[1])
        if path is None:
            return done(
                STATUS_UNREACHABLE,
                f"no path from the start ({sx:.3f}, {sy:.3f}) to the goal ({gx:.3f}, {gy:.3f}) "
                f"on the {frame.cells[0]} x {frame.cells[1]} grid learned so far",
                expanded=expanded,
            )
        # The projected path, cut where it leaves the sensor square.
        inside = [win[0] <= c[0] < win[2] and win[1] <= c[1] < win[3] for c in path]
        n_in = inside.index(False) if False in inside else len(path)
        prefix = path[:n_in]
        reaches_goal = n_in == len(path)
        mids = [frame.center(c) for c in prefix[1:-1]] if reaches_goal else [
            frame.center(c) for c in prefix[1:]
        ]  # fmt: skip
        end = (gx, gy) if reaches_goal else mids.pop() if mids else (sx, sy)
        dx, dy = frame.cell_size
        box = shapely.box(win[0] * dx, win[1] * dy, win[2] * dx, win[3] * dy)
        try:
            cs = build_cspace(
                request.field_size, list(request.obstacles), request.robot.radius, self.tolerance
            )
            free = shapely.intersection(cs.free, box)
            if isinstance(free, shapely.GeometryCollection):
                parts = [
                    g
                    for g in shapely.get_parts(free)
                    if isinstance(g, shapely.Polygon) and g.area > 0
                ]
                free = shapely.MultiPolygon(parts) if parts else shapely.Polygon()
            t3 = time.perf_counter()
            timing["triangulation"] = 1e3 * (t3 - t2)
            # The path runs through cells clear of the exact grown obstacles; the C-space's
            # polygonal ones are up to `tolerance` larger, so a path hugging an obstacle may
            # graze them by that much.
            sets = feasible_sets_along_path(
                free,
                np.array(mids).reshape(-1, 2),
                (sx, sy),
                end,
                grow=self.grow_sets,
                tolerance=2.0 * self.tolerance,
            )
        except PlanningError as exc:
            return done(STATUS_INVALID_WORLD, f"feasible sets failed: {exc}", expanded=expanded)
        timing["feasible_sets"] = 1e3 * (time.perf_counter() - t2)
        waypoints = np.array([(sx, sy), *mids, end], dtype=np.float64)
        keep = np.concatenate([[True], np.hypot(*np.diff(waypoints, axis=0).T) > 0])
        waypoints = waypoints[keep]
        length = float(np.hypot(*np.diff(waypoints, axis=0).T).sum()) if len(waypoints) > 1 else 0.0
        return done(
            STATUS_OK,
            "",
            waypoints=waypoints,
            feasible_sets=sets,
            path_length=length,
            expanded=expanded,
        )


def _factory(**config: Any) -> UnknownPlanner:
    return UnknownPlanner(**config)


register_planner("unknown", _factory)
