"""The global executive: every decision of the ``global_planner`` node, without ROS.

:class:`GlobalExecutive` owns the global planning state -- the map, the goal, the robot pose,
the last published plan -- and decides, for each event, whether to plan and what to publish.
The ROS node, the offline loop and a lockstep simulator drive the same object:

* events come in through ``on_obstacles``, ``on_goal``, ``on_pose``, ``on_replan_request``
  (and ``on_start``, ``reconfigure``, ``reject``), each with the current time ``now`` in
  seconds on any monotonic clock the caller chooses (ROS time, simulated time); the executive
  never reads a clock, so at simulated time it behaves exactly as at wall time;
* each returns a :class:`GlobalOutput`: a plan to publish now (or None), its id, a
  :class:`~hierplan.status.Status` to report (or None: unchanged) and a human-readable
  message.

Rules (the contract the node's documentation repeats):

* **Waiting.** Nothing is planned without a start pose (``NO_POSE``), a goal (``NO_GOAL``)
  and a map (``NO_PLAN`` "waiting for obstacles": no static obstacles were given and no
  obstacle list arrived yet; an empty first list is a map of an empty field).
* **Triggers.** A plan is made when the map changes (a valid obstacle list that differs from
  the current one, or the first one), on every goal (the same goal again also replans: a
  re-published goal is a request to plan), when the robot left the corridor (the union of
  the last plan's feasible sets) by more than ``corridor_tolerance``, when the planner says
  it needs a new plan (:meth:`GlobalPlanner.needs_replan`, the unknown-map planner's new map
  data), when there is no valid plan yet, when a follower asks (``on_replan_request``) and
  when a setting that changes the plan changes (``reconfigure``). A pose alone, inside the
  corridor, never replans.
* **Throttling.** Pose-driven replans and replan requests happen at most once per
  ``min_replan_interval`` after the previous planning attempt; map, goal and settings
  changes are never throttled.
* **Outcomes.** An ok plan is published (status ``OK``, naming the trigger). A plan that
  found no path (:attr:`PlanFailure.NO_PATH`) is published too, with no sets (status
  ``UNREACHABLE``), so nobody follows a corridor that may cross the new obstacles. Any other
  failure (start or goal occupied, no way back into the configuration space, a bad request,
  a failed construction) publishes nothing: the last valid plan stays, and the status
  (:data:`FAILURE_STATUS`) says why.
* **Bad input never replaces good state.** A refused obstacle list (see
  :func:`check_obstacles`; checked cheaply, before any polygon is built), an empty list while
  a non-empty map is known, a NaN pose or goal: status ``INVALID_INPUT`` naming the topic and
  the fault, and the last valid map and plan stay.
* **Outline bound.** An obstacle list may come with an outline bound (m, ``outline_bound`` of
  ``ObstacleArray``): each real obstacle lies inside its published polygons grown by it. The
  executive grows every polygon of the list by the bound (:func:`grow_by_outline_bound`, an
  outer polygonal approximation of the Minkowski sum with a disc of that radius) before it
  becomes the map, so the planner never sees an obstacle smaller than the real one. A world
  file's static obstacles are exact (bound 0).
* **Safety margin.** The executive owns it: ``robot`` is the bare robot, the planner plans
  for ``robot.radius + safety_margin`` and is built with ``recovery_margin=safety_margin``
  (a start that tracking error carried into the margin is led back).

The executive is not thread-safe: call it from one thread (the node's callbacks share one
mutually exclusive group).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence, Sized
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from hierplan.errors import HierplanError
from hierplan.geometry import ConvexPolygon
from hierplan.planning.cspace import grow_obstacles, segments_for_tolerance
from hierplan.planning.errors import ExecutiveConfigError, InvalidObstaclesError
from hierplan.planning.known import GlobalPlan, PlanFailure
from hierplan.planning.registry import GlobalPlanner, PlanRequest, make_planner
from hierplan.status import Status
from hierplan.world import MAP_FRAMES, SAFETY_MARGIN, Robot

__all__ = [
    "DEFAULT_FIELD_SIZE",
    "FAILURE_STATUS",
    "OUTLINE_GROWTH_TOLERANCE",
    "GlobalExecutive",
    "GlobalExecutiveConfig",
    "GlobalOutput",
    "check_obstacles",
    "grow_by_outline_bound",
]

#: The paper's field, m (width, height).
DEFAULT_FIELD_SIZE = (3.6576, 2.4384)

#: What the executive reports for each typed planner failure.
FAILURE_STATUS: Mapping[PlanFailure, Status] = MappingProxyType(
    {
        PlanFailure.INVALID_REQUEST: Status.INVALID_INPUT,
        PlanFailure.START_OCCUPIED: Status.START_OCCUPIED,
        PlanFailure.GOAL_OCCUPIED: Status.GOAL_OCCUPIED,
        PlanFailure.START_OUTSIDE_CSPACE: Status.START_OUTSIDE_CSPACE,
        PlanFailure.NO_PATH: Status.UNREACHABLE,
        PlanFailure.CONSTRUCTION_FAILED: Status.INVALID_INPUT,
    }
)

_KEEP = "keeping the last valid plan"

#: m: the most the polygon grown by an outline bound may extend beyond the exact growth.
OUTLINE_GROWTH_TOLERANCE = 0.001


@dataclass(frozen=True)
class GlobalExecutiveConfig:
    """The executive's own settings (the planner's are its options).

    Attributes:
        corridor_tolerance: replan when the robot is farther than this outside the union of
            the plan's feasible sets, m (>= 0).
        min_replan_interval: least time between pose-driven (or requested) replans and the
            previous planning attempt, s (>= 0).
        max_obstacles: most obstacles one list may hold (>= 1).
        max_vertices: most vertices one obstacle polygon may have (>= 3).
        max_outline_bound: largest outline bound an obstacle list may carry, m (>= 0).
        field_slack: how far outside the field ``[0, w] x [0, h]`` an obstacle vertex may lie,
            m (>= 0; generous: obstacles may reach over the field's edge).

    Raises:
        ExecutiveConfigError: a value out of range (the message names it).
    """

    corridor_tolerance: float = 0.05
    min_replan_interval: float = 0.5
    max_obstacles: int = 1000
    max_vertices: int = 256
    field_slack: float = 1.0
    max_outline_bound: float = 0.5

    def __post_init__(self) -> None:
        for name in (
            "corridor_tolerance",
            "min_replan_interval",
            "field_slack",
            "max_outline_bound",
        ):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, int | float)
                or not (math.isfinite(v) and v >= 0)
            ):
                raise ExecutiveConfigError(f"{name} must be a finite number >= 0, got {v!r}")
        for name, least in (("max_obstacles", 1), ("max_vertices", 3)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < least:
                raise ExecutiveConfigError(f"{name} must be an integer >= {least}, got {v!r}")


@dataclass(frozen=True)
class GlobalOutput:
    """What one event asks the caller to do.

    Attributes:
        plan: a plan to publish now (ok, or failed with no path and no sets), else None.
        plan_id: the id of ``plan`` (1, 2, ... in publishing order); without a plan, the id
            of the last published one (0: none yet).
        status: the status to report now; None: unchanged (nothing to report).
        message: what happened, for ``planner_status`` (or, with ``status`` None, a note for
            the log; may be empty).
    """

    plan: GlobalPlan | None = None
    plan_id: int = 0
    status: Status | None = None
    message: str = ""


def _finite(values: Sequence[float]) -> bool:
    return all(isinstance(v, int | float) and math.isfinite(v) for v in values)


def check_obstacles(
    obstacles: Sequence[ConvexPolygon | ArrayLike],
    ids: Sequence[int],
    field_size: tuple[float, float],
    config: GlobalExecutiveConfig,
) -> tuple[list[ConvexPolygon], list[int]]:
    """Validate an obstacle list, cheapest checks first, and build its polygons.

    Args:
        obstacles: each a :class:`ConvexPolygon` or an (n, 2) vertex loop, m, in either
            orientation.
        ids: stable ids, one per obstacle (a negative id becomes the obstacle's index), or
            empty for 0..n-1.
        field_size: (width, height), m.
        config: the limits (``max_obstacles``, ``max_vertices``, ``field_slack``).

    Returns:
        The polygons (counter-clockwise) and their ids.

    Raises:
        InvalidObstaclesError: more than ``max_obstacles`` obstacles; a count of ids that is
            not the count of obstacles; an obstacle with more than ``max_vertices`` vertices
            (refused before its array is even built, since building a convex polygon of
            thousands of vertices costs about a second), not an (n, 2) array of numbers, a
            NaN or infinite coordinate, a vertex more than ``field_slack`` outside the field,
            or a loop that is not a convex polygon. The message names the obstacle (index
            and id) and the fault.
    """
    n = len(obstacles)
    if n > config.max_obstacles:
        raise InvalidObstaclesError(f"{n} obstacles, more than the limit of {config.max_obstacles}")
    if ids and len(ids) != n:
        raise InvalidObstaclesError(f"{len(ids)} ids for {n} obstacles")
    out_ids = [int(ids[i]) if ids and int(ids[i]) >= 0 else i for i in range(n)]
    w, h = field_size
    slack = config.field_slack
    arrays: list[np.ndarray[Any, np.dtype[np.float64]]] = []
    for i, ob in enumerate(obstacles):
        label = f"obstacles[{i}] (id {out_ids[i]})"
        if isinstance(ob, ConvexPolygon):
            v = ob.vertices
        else:
            count = len(ob) if isinstance(ob, Sized) else None
            if count is not None and count > config.max_vertices:
                raise InvalidObstaclesError(
                    f"{label}: {count} vertices, more than the limit of {config.max_vertices}"
                )
            try:
                v = np.asarray(ob, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise InvalidObstaclesError(f"{label}: vertices are not numbers: {exc}") from None
        if v.ndim != 2 or v.shape[1] != 2:
            raise InvalidObstaclesError(f"{label}: vertices must be (n, 2), got shape {v.shape}")
        if v.shape[0] > config.max_vertices:
            raise InvalidObstaclesError(
                f"{label}: {v.shape[0]} vertices, more than the limit of {config.max_vertices}"
            )
        if v.shape[0] < 3:
            raise InvalidObstaclesError(f"{label}: {v.shape[0]} vertices, a polygon needs 3")
        if not np.all(np.isfinite(v)):
            raise InvalidObstaclesError(f"{label}: a NaN or infinite coordinate")
        lo, hi = v.min(axis=0), v.max(axis=0)
        if lo[0] < -slack or lo[1] < -slack or hi[0] > w + slack or hi[1] > h + slack:
            raise InvalidObstaclesError(
                f"{label}: a vertex more than {slack} m outside the field [0, {w}] x [0, {h}]"
            )
        arrays.append(v)
    polys: list[ConvexPolygon] = []
    for i, (ob, v) in enumerate(zip(obstacles, arrays, strict=True)):
        if isinstance(ob, ConvexPolygon):
            polys.append(ob)
            continue
        try:
            polys.append(ConvexPolygon.from_vertices(v))
        except HierplanError as exc:
            raise InvalidObstaclesError(f"obstacles[{i}] (id {out_ids[i]}): {exc}") from None
    return polys, out_ids


def grow_by_outline_bound(
    polygons: Sequence[ConvexPolygon], bound: float, tolerance: float = OUTLINE_GROWTH_TOLERANCE
) -> list[ConvexPolygon]:
    """Each polygon grown by ``bound`` (m, >= 0): the exact Minkowski sum with the regular
    polygon circumscribed about the disc of radius ``bound``, so it contains every point
    within ``bound`` of the polygon and reaches at most ``tolerance`` (m) farther. The
    polygons themselves (not copies) for a bound of 0.

    Raises:
        InvalidObstaclesError: ``bound`` is not a finite number >= 0.
    """
    if isinstance(bound, bool) or not (
        isinstance(bound, int | float) and math.isfinite(bound) and bound >= 0
    ):
        raise InvalidObstaclesError(f"outline_bound must be a finite number >= 0 m, got {bound!r}")
    if bound == 0 or not polygons:
        return list(polygons)
    grown = grow_obstacles(polygons, float(bound), segments_for_tolerance(float(bound), tolerance))
    return [ConvexPolygon.from_vertices(g) for g in grown]


def _same_map(a: Sequence[ConvexPolygon], b: Sequence[ConvexPolygon]) -> bool:
    return len(a) == len(b) and all(
        p.vertices.shape == q.vertices.shape and np.allclose(p.vertices, q.vertices)
        for p, q in zip(a, b, strict=True)
    )


def _check_geometry(
    field_size: tuple[float, float], robot: Robot, safety_margin: float
) -> tuple[float, float]:
    w, h = field_size
    if not (_finite((w, h)) and w > 0 and h > 0):
        raise ExecutiveConfigError(f"field size must be two positive numbers, got {field_size}")
    r = robot.radius
    if not (_finite((r,)) and r > 0):
        raise ExecutiveConfigError(f"robot radius must be a positive number of metres, got {r}")
    m = safety_margin
    if isinstance(m, bool) or not (_finite((m,)) and m >= 0):
        raise ExecutiveConfigError(f"safety margin must be a finite number >= 0 m, got {m!r}")
    return float(w), float(h)


def _build_planner(
    planner: str | GlobalPlanner, options: Mapping[str, Any], safety_margin: float
) -> GlobalPlanner:
    if isinstance(planner, str):
        if "recovery_margin" in options:
            raise ExecutiveConfigError(
                "planner options must not set recovery_margin: the executive passes its "
                "safety margin"
            )
        return make_planner(planner, recovery_margin=float(safety_margin), **options)
    if options:
        raise ExecutiveConfigError("planner options only apply to a planner given by name")
    if not math.isclose(planner.recovery_margin, safety_margin, abs_tol=1e-12):
        raise ExecutiveConfigError(
            f"planner {planner.name!r} has recovery_margin {planner.recovery_margin} m, not the "
            f"safety margin {safety_margin} m (build it with recovery_margin=safety_margin, "
            "or pass its registered name)"
        )
    return planner


class GlobalExecutive:
    """Decides when to plan and what to publish (see the module docstring for the rules).

    Args:
        planner: a registered planner name (``"known"``, ``"unknown"``; built with
            ``planner_options`` and ``recovery_margin=safety_margin``), or a planner object
            whose ``recovery_margin`` equals ``safety_margin``.
        config: corridor tolerance, throttling and input limits.
        field_size: (width, height) of the field ``[0, w] x [0, h]``, m.
        robot: the bare robot (its radius without the safety margin), m.
        safety_margin: added to ``robot.radius`` for planning, m (>= 0); also the planner's
            recovery margin.
        static_obstacles: a known map (e.g. a world file's obstacles); None: wait for the
            first ``on_obstacles``.
        start: the robot's pose (x m, y m, heading rad), if known.
        goal: the goal (x, y), m, if known.
        static_obstacle_ids: ids of ``static_obstacles`` (empty: 0..n-1).
        planner_options: keyword configuration for a planner given by name.

    Raises:
        ExecutiveConfigError: a bad field size, radius or margin, ``planner_options`` that set
            ``recovery_margin`` (or given with a planner object), a planner object with
            another recovery margin, or static obstacle ids of another count.
        PlanningError: the planner name is not registered (:class:`PlannerNotFoundError`) or
            its factory rejected the options.
    """

    def __init__(
        self,
        planner: str | GlobalPlanner,
        config: GlobalExecutiveConfig | None = None,
        field_size: tuple[float, float] = DEFAULT_FIELD_SIZE,
        robot: Robot | None = None,
        safety_margin: float = SAFETY_MARGIN,
        static_obstacles: Sequence[ConvexPolygon] | None = None,
        start: tuple[float, float, float] | None = None,
        goal: tuple[float, float] | None = None,
        *,
        static_obstacle_ids: Sequence[int] = (),
        planner_options: Mapping[str, Any] | None = None,
    ) -> None:
        robot = Robot() if robot is None else robot
        self._field = _check_geometry(field_size, robot, safety_margin)
        self._robot = robot
        self._margin = float(safety_margin)
        self._config = GlobalExecutiveConfig() if config is None else config
        self._planner_spec = planner
        self._options: dict[str, Any] = dict(planner_options or {})
        self._planner = _build_planner(planner, self._options, self._margin)
        obstacles = list(static_obstacles or ())
        if static_obstacle_ids and len(static_obstacle_ids) != len(obstacles):
            raise ExecutiveConfigError(
                f"{len(static_obstacle_ids)} static obstacle ids for {len(obstacles)} obstacles"
            )
        self._obstacles = obstacles
        self._ids = list(static_obstacle_ids) or list(range(len(obstacles)))
        self._have_map = static_obstacles is not None
        self._start = None if start is None else (float(start[0]), float(start[1]), float(start[2]))
        self._goal = None if goal is None else (float(goal[0]), float(goal[1]))
        self._plan: GlobalPlan | None = None
        self._plan_id = 0
        self._last_attempt = -math.inf

    # ----- state ---------------------------------------------------------------------------
    @property
    def planner(self) -> GlobalPlanner:
        """The planner in use."""
        return self._planner

    @property
    def planner_name(self) -> str:
        """The planner's name (``known/funnel``, ``unknown/dstar-lite``, ...)."""
        return self._planner.name

    @property
    def config(self) -> GlobalExecutiveConfig:
        """The executive's settings."""
        return self._config

    @property
    def safety_margin(self) -> float:
        """The safety margin, m."""
        return self._margin

    @property
    def robot(self) -> Robot:
        """The bare robot."""
        return self._robot

    @property
    def planned_radius(self) -> float:
        """The radius the planner plans for: the bare radius plus the safety margin, m."""
        return self._robot.radius + self._margin

    @property
    def field_size(self) -> tuple[float, float]:
        """(width, height) of the field, m."""
        return self._field

    @property
    def obstacles(self) -> list[ConvexPolygon]:
        """The current map (a copy)."""
        return list(self._obstacles)

    @property
    def has_map(self) -> bool:
        """Whether a map is known (static obstacles, or an obstacle list arrived)."""
        return self._have_map

    @property
    def start(self) -> tuple[float, float, float] | None:
        """The latest robot pose (x, y, heading), or None."""
        return self._start

    @property
    def goal(self) -> tuple[float, float] | None:
        """The goal (x, y), or None."""
        return self._goal

    @property
    def plan(self) -> GlobalPlan | None:
        """The last published plan (ok, or an empty no-path one), or None."""
        return self._plan

    @property
    def plan_id(self) -> int:
        """The id of the last published plan (0: none)."""
        return self._plan_id

    def request(self) -> PlanRequest | None:
        """What the planner would be asked now (planned radius = bare + margin), or None
        without a start or a goal."""
        if self._start is None or self._goal is None:
            return None
        return PlanRequest(
            field_size=self._field,
            robot=dataclasses.replace(self._robot, radius=self.planned_radius),
            obstacles=list(self._obstacles),
            start=self._start,
            goal=self._goal,
            obstacle_ids=list(self._ids),
        )

    def corridor_distance(self, xy: tuple[float, float]) -> float:
        """How far (m) ``xy`` lies outside the union of the last plan's feasible sets (<= 0
        inside one); infinite without an ok plan."""
        plan = self._plan
        if plan is None or not plan.ok:
            return math.inf
        return min((-s.margin(xy) for s in plan.feasible_sets), default=math.inf)

    def in_corridor(self, xy: tuple[float, float]) -> bool:
        """Whether ``xy`` is still in the corridor: within ``corridor_tolerance`` of the last
        ok plan's feasible sets (False without one)."""
        return self.corridor_distance(xy) <= self._config.corridor_tolerance

    # ----- events --------------------------------------------------------------------------
    def on_start(self, now: float) -> GlobalOutput:
        """The first attempt, at start-up (a plan when start, goal and map are all known,
        else the waiting status)."""
        return self._replan("start-up", now)

    def on_obstacles(
        self,
        obstacles: Sequence[ConvexPolygon | ArrayLike],
        ids: Sequence[int],
        now: float,
        topic: str = "obstacles",
        outline_bound: float = 0.0,
        frame: str = "map",
    ) -> GlobalOutput:
        """A new obstacle list (the map), e.g. from the localiser.

        ``obstacles`` are polygons or (n, 2) vertex loops (m; the convex pieces of a
        non-convex obstacle share its id); ``ids`` one per obstacle (negative: use the index)
        or empty; ``outline_bound`` (m) how far each real obstacle may reach beyond its
        polygons: every polygon is grown by it (:func:`grow_by_outline_bound`) before it
        becomes the map. Refused (``INVALID_INPUT`` naming ``topic`` and the fault, map and
        plan unchanged): anything :func:`check_obstacles` refuses, a bound that is not a
        finite number in [0, ``max_outline_bound``], and an empty list while a non-empty map
        is known, or a ``frame`` (the message's frame id) other than ``map`` or empty. The same
        map as the current one (with a plan) changes nothing; a new or first map (a new bound
        included) replans at once.
        """
        if frame not in MAP_FRAMES:
            return self._wrong_frame(topic, frame)
        limit = self._config.max_outline_bound
        if isinstance(outline_bound, bool) or not (
            isinstance(outline_bound, int | float)
            and math.isfinite(outline_bound)
            and 0 <= outline_bound <= limit
        ):
            return self.reject(
                topic,
                f"outline_bound: expected a finite number in [0, {limit}] m, got "
                f"{outline_bound!r}; keeping the last valid map",
            )
        try:
            polys, out_ids = check_obstacles(obstacles, ids, self._field, self._config)
            polys = grow_by_outline_bound(polys, float(outline_bound))
        except InvalidObstaclesError as exc:
            return self.reject(topic, f"{exc}; keeping the last valid map")
        if not polys and self._obstacles:
            return self.reject(
                topic,
                f"an empty obstacle list; keeping the last valid map of {len(self._obstacles)}",
            )
        first = not self._have_map
        self._have_map = True
        if not first and self._plan is not None and _same_map(polys, self._obstacles):
            return self._quiet()
        self._obstacles, self._ids = polys, out_ids
        return self._replan(f"{len(polys)} obstacles received", now)

    def on_goal(
        self, goal: tuple[float, float], now: float, topic: str = "goal_pose", frame: str = "map"
    ) -> GlobalOutput:
        """A goal (x, y), m: always replans (the same goal again too), never throttled. A NaN
        or infinite goal, or one in another ``frame`` than ``map`` (or empty), is refused
        (``INVALID_INPUT``, goal unchanged)."""
        if frame not in MAP_FRAMES:
            return self._wrong_frame(topic, frame)
        if len(goal) != 2 or not _finite(goal):
            return self.reject(topic, f"{tuple(goal)} has a NaN or infinite value")
        self._goal = (float(goal[0]), float(goal[1]))
        return self._replan(f"new goal ({self._goal[0]:.3f}, {self._goal[1]:.3f})", now)

    def on_pose(
        self,
        pose: tuple[float, float, float],
        now: float,
        topic: str = "robot_pose",
        frame: str = "map",
    ) -> GlobalOutput:
        """A robot pose (x m, y m, heading rad). Replans, at most once per
        ``min_replan_interval``, when there is no ok plan, when the robot left the corridor,
        or when the planner needs it; otherwise nothing. A NaN or infinite pose, or one in
        another ``frame`` than ``map`` (or empty), is refused (``INVALID_INPUT``, pose
        unchanged)."""
        if frame not in MAP_FRAMES:
            return self._wrong_frame(topic, frame)
        if len(pose) != 3 or not _finite(pose):
            return self.reject(topic, f"{tuple(pose)} has a NaN or infinite value")
        self._start = (float(pose[0]), float(pose[1]), float(pose[2]))
        if self._throttled(now):
            return self._quiet()
        plan = self._plan
        if plan is None or not plan.ok:
            return self._replan("robot pose (no valid plan yet)", now)
        away = self.corridor_distance(self._start[:2])
        if away > self._config.corridor_tolerance:
            return self._replan(f"robot left the corridor by {away:.3f} m", now)
        request = self.request()
        if request is not None and self._planner.needs_replan(request):
            return self._replan("the planner asked to replan (new map data)", now)
        return self._quiet()

    def on_replan_request(self, who: str, reason: str, now: float) -> GlobalOutput:
        """A follower (``who``, e.g. ``/rhc_planner``) cannot follow the plan (``reason``):
        replan from the latest pose, at most once per ``min_replan_interval``. The status of
        the plan names ``who`` and ``reason``. Within the interval: no status, a log note."""
        who = who or "a follower"
        if self._throttled(now):
            return self._quiet(f"replan request from {who} within min_replan_interval")
        return self._replan(f"{who} asked: {reason}", now)

    def reconfigure(
        self,
        now: float,
        *,
        why: str = "settings changed",
        config: GlobalExecutiveConfig | None = None,
        field_size: tuple[float, float] | None = None,
        robot: Robot | None = None,
        safety_margin: float | None = None,
        planner: str | GlobalPlanner | None = None,
        planner_options: Mapping[str, Any] | None = None,
    ) -> GlobalOutput:
        """Change settings (None: keep). All or nothing: a refused change (bad value, planner
        not available) gives ``INVALID_INPUT`` and keeps every setting. A new planner (name,
        options or safety margin; the planner is rebuilt and forgets what it learned), field
        or robot replans at once (status naming ``why``); a new ``config`` alone does not.
        """
        field = self._field if field_size is None else field_size
        bare = self._robot if robot is None else robot
        margin = self._margin if safety_margin is None else safety_margin
        spec = self._planner_spec if planner is None else planner
        options = self._options if planner_options is None else dict(planner_options)
        try:
            field = _check_geometry(field, bare, margin)
            rebuild = planner is not None or planner_options is not None or margin != self._margin
            new = _build_planner(spec, options, float(margin)) if rebuild else self._planner
        except HierplanError as exc:
            return GlobalOutput(
                plan_id=self._plan_id,
                status=Status.INVALID_INPUT,
                message=f"{why}: {exc}; keeping the previous settings",
            )
        replan = rebuild or field != self._field or bare != self._robot
        self._field, self._robot, self._margin = field, bare, float(margin)
        self._planner_spec, self._options, self._planner = spec, options, new
        if config is not None:
            self._config = config
        return self._replan(why, now) if replan else self._quiet()

    def reject(self, topic: str, fault: str) -> GlobalOutput:
        """Report input refused before it reached the executive's state (e.g. a message in a
        wrong frame): ``INVALID_INPUT`` "``topic``: ``fault``", nothing else changes."""
        return GlobalOutput(
            plan_id=self._plan_id, status=Status.INVALID_INPUT, message=f"{topic}: {fault}"
        )

    def _wrong_frame(self, topic: str, frame: str) -> GlobalOutput:
        return self.reject(topic, f"frame {frame!r} is not 'map'")

    # ----- planning ------------------------------------------------------------------------
    def _throttled(self, now: float) -> bool:
        return now - self._last_attempt < self._config.min_replan_interval

    def _quiet(self, note: str = "") -> GlobalOutput:
        return GlobalOutput(plan_id=self._plan_id, message=note)

    def _report(self, status: Status, message: str) -> GlobalOutput:
        return GlobalOutput(plan_id=self._plan_id, status=status, message=message)

    def _publish(self, plan: GlobalPlan, status: Status, message: str) -> GlobalOutput:
        self._plan = plan
        self._plan_id += 1
        return GlobalOutput(plan=plan, plan_id=self._plan_id, status=status, message=message)

    def _replan(self, why: str, now: float) -> GlobalOutput:
        self._last_attempt = now
        if self._start is None:
            return self._report(Status.NO_POSE, "waiting for robot_pose")
        if self._goal is None:
            return self._report(Status.NO_GOAL, "waiting for goal_pose")
        if not self._have_map:
            return self._report(
                Status.NO_PLAN, "waiting for obstacles (no static map and no obstacles yet)"
            )
        request = self.request()
        assert request is not None
        try:
            plan = self._planner.plan(request)
        except (HierplanError, ValueError, ArithmeticError) as exc:
            return self._report(Status.INVALID_INPUT, f"planning failed: {exc}; {_KEEP}")
        if plan.ok:
            note = self._planner.last_note
            return self._publish(
                plan,
                Status.OK,
                f"plan {self._plan_id + 1} ({why}): {len(plan.feasible_sets)} sets, path "
                f"{plan.path_length:.3f} m, {plan.timing_ms.get('total', 0.0):.1f} ms"
                + (f"; {note}" if note else ""),
            )
        failure = plan.failure if plan.failure is not None else PlanFailure.INVALID_REQUEST
        if failure is PlanFailure.NO_PATH:
            empty = dataclasses.replace(plan, feasible_sets=[], waypoints=np.zeros((0, 2)))
            return self._publish(empty, Status.UNREACHABLE, plan.message)
        return self._report(FAILURE_STATUS[failure], f"{plan.message}; {_KEEP}")
