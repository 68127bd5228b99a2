"""Node ``global_planner``: convex feasible sets and a global path (paper Sec. III.A, III.B.1).

Inputs: ``obstacles`` (hierplan_msgs/ObstacleArray, LATCHED), ``robot_pose`` (PoseStamped,
POSE), ``goal_pose`` (PoseStamped, LATCHED), all in frame ``map``. With ``world_file`` (a path
or a bundled world name) the field, robot radius, obstacles, start and goal come from that
static map; ``goal_pose`` and ``robot_pose`` still override the goal and start, ``obstacles``
messages replace the obstacles. Without ``world_file`` nothing is planned before the first
``obstacles`` message (an empty array counts): status NO_PLAN "waiting for obstacles".

Outputs: ``feasible_sets`` (hierplan_msgs/FeasibleSetArray, LATCHED: reliable, transient-local,
depth 1), ``global_path`` (nav_msgs/Path, frame map), ``feasible_set_markers``
(visualization_msgs/MarkerArray) and ``planner_status``.

The planner is picked by ``mode`` from :mod:`hierplan.planning.registry` (``known``; ``unknown``
when :mod:`hierplan.grid` registers it). It replans when the obstacles or the goal change, when
the robot leaves the corridor (the union of the sets, with ``corridor_tolerance``), and, in
``unknown`` mode, when the planner says new map data needs it -- never just because a pose
arrived -- and when a follower asks on ``replan_request`` (hierplan_msgs/PlannerStatus, COMMAND
QoS: the rhc_planner, when every solve fails with the robot stopped; at most once per
``min_replan_interval``). In either mode a robot pose inside the safety margin
(``recovery_margin`` of ``robot_radius``; tracking error) gets a plan that leads it back into the
configuration space, its status naming the way back. Bad input (a malformed polygon, NaN, a goal in an obstacle, a wrong frame) is reported
on ``planner_status`` and the last valid plan stays published. When a valid request has no path,
an empty FeasibleSetArray with status UNREACHABLE replaces the plan, so nobody follows a corridor
that may cross the new obstacles.
"""

from __future__ import annotations

import contextlib
import math
import threading
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.parameter import Parameter
from visualization_msgs.msg import Marker, MarkerArray

from hierplan.errors import HierplanError
from hierplan.geometry import ConvexPolygon
from hierplan.planning import (
    DEFAULT_TOLERANCE,
    METHODS,
    STATUS_OK,
    STATUS_UNREACHABLE,
    GlobalPlan,
    GlobalPlanner,
    PlanRequest,
    available_planners,
    make_planner,
)
from hierplan.ros.convert import msg_to_polygon, polygon_to_msg, pose_stamped, pose_to_xytheta
from hierplan.ros.node import StatusPublisher, run_node
from hierplan.ros.qos import COMMAND, LATCHED, POSE
from hierplan.world import Robot, load_world
from hierplan_msgs.msg import FeasibleSetArray, ObstacleArray, PlannerStatus

# The unknown-map planner registers itself as "unknown" when hierplan.grid is imported.
with contextlib.suppress(ImportError):
    import hierplan.grid  # noqa: F401

__all__ = ["GlobalPlannerNode", "main"]

MODES = ("known", "unknown")
FRAME = "map"
_REPLAN_PARAMS = {
    "method",
    "robot_radius",
    "field_size",
    "approximation_tolerance",
    "sensor_horizon",
    "grid_resolution",
    "connectivity",
    "algorithm",
    "recovery_margin",
}


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class GlobalPlannerNode(Node):
    """The global planner node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("global_planner")

        def ro(text: str, **kw: Any) -> ParameterDescriptor:
            return ParameterDescriptor(description=f"{text} (read at start)", read_only=True, **kw)

        def rw(text: str, **kw: Any) -> ParameterDescriptor:
            return ParameterDescriptor(description=text, **kw)

        def frange(lo: float, hi: float) -> dict[str, Any]:
            return {"floating_point_range": [FloatingPointRange(from_value=lo, to_value=hi)]}

        def irange(lo: int, hi: int, step: int = 1) -> dict[str, Any]:
            return {"integer_range": [IntegerRange(from_value=lo, to_value=hi, step=step)]}

        self.declare_parameter("mode", "known", ro("global planner: known | unknown"))
        self.declare_parameter(
            "world_file", "", ro("static map (world YAML path or bundled name); empty: topics")
        )
        self.declare_parameter(
            "method", "funnel", rw("known-map channel search: funnel | centroid")
        )
        self.declare_parameter(
            "robot_radius",
            Robot().radius,
            rw(
                "robot disc radius, m (the world file's when world_file is set)",
                **frange(0.001, 2.0),
            ),
        )
        self.declare_parameter(
            "field_size",
            [3.6576, 2.4384],
            rw("field width, height in m when no world_file: the field is [0,w] x [0,h]"),
        )
        self.declare_parameter(
            "approximation_tolerance",
            DEFAULT_TOLERANCE,
            rw(
                "most the polygonal grown obstacles may exceed the exact ones, m",
                **frange(1e-4, 0.1),
            ),
        )
        self.declare_parameter(
            "corridor_tolerance",
            0.05,
            rw(
                "replan when the robot is farther than this outside the sets, m", **frange(0.0, 5.0)
            ),
        )
        self.declare_parameter(
            "min_replan_interval",
            0.5,
            rw("least time between replans triggered by the robot pose, s", **frange(0.0, 60.0)),
        )
        self.declare_parameter(
            "sensor_horizon", 10, rw("unknown mode: sensed half-square, cells", **irange(1, 1000))
        )
        self.declare_parameter(
            "grid_resolution", 0.05, rw("unknown mode: grid cell side, m", **frange(0.001, 1.0))
        )
        self.declare_parameter(
            "connectivity", 8, rw("unknown mode: grid connectivity, 4 or 8", **irange(4, 8, 4))
        )
        self.declare_parameter(
            "algorithm", "dstar-lite", rw("unknown mode: dstar-lite | lpastar | astar")
        )
        self.declare_parameter(
            "recovery_margin",
            0.02,
            rw(
                "the part of robot_radius that is safety margin, m (known and unknown mode); a "
                "robot pose inside it (clear of robot_radius - recovery_margin) gets a plan back "
                "into the configuration space instead of a refusal (0: refuse); default: the "
                "graph's 0.02 m safety margin",
                **frange(0.0, 1.0),
            ),
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._lock = threading.RLock()
        self._status = StatusPublisher(self)
        self._sets_pub = self.create_publisher(FeasibleSetArray, "feasible_sets", LATCHED)
        self._path_pub = self.create_publisher(Path, "global_path", LATCHED)
        self._marker_pub = self.create_publisher(MarkerArray, "feasible_set_markers", LATCHED)
        self._plan_id = 0
        self._plan: GlobalPlan | None = None
        self._planner: GlobalPlanner | None = None
        self._planner_name = ""
        self._obstacles: list[ConvexPolygon] = []
        self._obstacle_ids: list[int] = []
        self._start: tuple[float, float, float] | None = None
        self._goal: tuple[float, float] | None = None
        self._world_robot: Robot | None = None
        self._world_field: tuple[float, float] | None = None
        self._last_replan = -math.inf
        self._pending_params: dict[str, Any] = {}
        self._radius_override: float | None = None
        # Whether an obstacle map is known: from the world file, or once an ``obstacles``
        # message arrived. Without one nothing is planned: a plan for an empty field, made
        # because a pose came before the camera's first obstacles, would run through them.
        self._have_map = False

        world_file = str(self.get_parameter("world_file").value)
        if world_file:
            try:
                world = load_world(world_file)
            except HierplanError as exc:
                self._status.set(PlannerStatus.INVALID_INPUT, f"world_file: {exc}")
            else:
                self._world_field = world.field_size
                self._world_robot = world.robot
                self._obstacles = list(world.obstacles)
                self._obstacle_ids = list(world.obstacle_ids)
                self._have_map = True
                self._start = world.start
                self._goal = world.goal
                self.get_logger().info(
                    f"static map {world.name!r}: {len(world.obstacles)} obstacles"
                )

        group = MutuallyExclusiveCallbackGroup()
        self.create_subscription(
            ObstacleArray, "obstacles", self._on_obstacles, LATCHED, callback_group=group
        )
        self.create_subscription(
            PoseStamped, "robot_pose", self._on_pose, POSE, callback_group=group
        )
        self.create_subscription(
            PoseStamped, "goal_pose", self._on_goal, LATCHED, callback_group=group
        )
        self.create_subscription(
            PlannerStatus, "replan_request", self._on_replan_request, COMMAND, callback_group=group
        )
        self.create_timer(0.2, self._apply_pending_params, callback_group=group)
        self.create_timer(2.0, self._status.republish, callback_group=group)
        self._make_planner()
        self._replan("start-up")

    # ----- configuration ------------------------------------------------------------------
    def _param(self, name: str) -> Any:
        if name in self._pending_params:
            return self._pending_params[name]
        return self.get_parameter(name).value

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for prm in params:
            v = prm.value
            if prm.name == "method" and v not in METHODS:
                return SetParametersResult(
                    successful=False, reason=f"method must be one of {', '.join(METHODS)}"
                )
            if prm.name == "mode" and v not in MODES:
                return SetParametersResult(
                    successful=False, reason=f"mode must be one of {', '.join(MODES)}"
                )
            if prm.name == "field_size":
                vals = list(v) if v is not None else []
                if len(vals) != 2 or not all(
                    isinstance(x, float | int) and math.isfinite(x) and x > 0 for x in vals
                ):
                    return SetParametersResult(
                        successful=False, reason="field_size must be two positive numbers [w, h]"
                    )
            if prm.name == "algorithm" and (not isinstance(v, str) or not v):
                return SetParametersResult(successful=False, reason="algorithm must be a name")
        # Applied (planner rebuilt, replanned) from a timer: the callback must not plan.
        with self._lock:
            for prm in params:
                if prm.name in _REPLAN_PARAMS:
                    self._pending_params[prm.name] = prm.value
                if prm.name == "robot_radius":
                    # Set at run time: overrides the world file's radius from now on.
                    self._radius_override = float(prm.value)
        return SetParametersResult(successful=True)

    def _apply_pending_params(self) -> None:
        with self._lock:
            if not self._pending_params:
                return
            changed = sorted(self._pending_params)
            self._make_planner()
            self._pending_params.clear()
            self._replan(f"parameters changed: {', '.join(changed)}")

    def _make_planner(self) -> None:
        mode = str(self.get_parameter("mode").value)
        if mode == "known":
            config: dict[str, Any] = {
                "method": str(self._param("method")),
                "tolerance": float(self._param("approximation_tolerance")),
                "recovery_margin": float(self._param("recovery_margin")),
            }
        else:
            config = {
                "sensor_horizon": int(self._param("sensor_horizon")),
                "grid_resolution": float(self._param("grid_resolution")),
                "connectivity": int(self._param("connectivity")),
                "algorithm": str(self._param("algorithm")),
                "tolerance": float(self._param("approximation_tolerance")),
                "recovery_margin": float(self._param("recovery_margin")),
            }
        try:
            self._planner = make_planner(mode, **config)
        except HierplanError as exc:
            self._planner = None
            self._status.set(
                PlannerStatus.INVALID_INPUT,
                f"planner {mode!r} not available: {exc} (registered: "
                f"{', '.join(available_planners()) or 'none'})",
            )
            return
        name = getattr(self._planner, "name", mode)
        self._planner_name = str(name)
        self.get_logger().info(f"planner {self._planner_name}")

    # ----- inputs -------------------------------------------------------------------------
    def _frame_ok(self, what: str, frame: str) -> bool:
        if frame not in ("", FRAME):
            self._status.set(
                PlannerStatus.INVALID_INPUT, f"{what}: frame {frame!r} is not {FRAME!r}"
            )
            return False
        return True

    def _on_obstacles(self, msg: ObstacleArray) -> None:
        if not self._frame_ok("obstacles", msg.header.frame_id):
            return
        polys: list[ConvexPolygon] = []
        ids: list[int] = []
        for i, m in enumerate(msg.obstacles):
            try:
                polys.append(msg_to_polygon(m))
            except HierplanError as exc:
                self._status.set(
                    PlannerStatus.INVALID_INPUT,
                    f"obstacles[{i}] (id {m.id}): {exc}; keeping the last valid plan",
                )
                return
            ids.append(int(m.id) if m.id >= 0 else i)
        with self._lock:
            first = not self._have_map
            self._have_map = True
            same = (
                not first
                and len(polys) == len(self._obstacles)
                and all(
                    a.vertices.shape == b.vertices.shape and np.allclose(a.vertices, b.vertices)
                    for a, b in zip(polys, self._obstacles, strict=True)
                )
            )
            if same and self._plan is not None:
                return
            self._obstacles, self._obstacle_ids = polys, ids
            self._replan(f"{len(polys)} obstacles received")

    def _on_goal(self, msg: PoseStamped) -> None:
        if not self._frame_ok("goal_pose", msg.header.frame_id):
            return
        x, y, _ = pose_to_xytheta(msg)
        if not _finite(x, y):
            self._status.set(PlannerStatus.INVALID_INPUT, "goal_pose has a NaN or infinite value")
            return
        with self._lock:
            if self._goal is not None and self._plan is not None and self._goal == (x, y):
                return
            self._goal = (x, y)
            self._replan(f"new goal ({x:.3f}, {y:.3f})")

    def _on_pose(self, msg: PoseStamped) -> None:
        if not self._frame_ok("robot_pose", msg.header.frame_id):
            return
        x, y, th = pose_to_xytheta(msg)
        if not _finite(x, y, th):
            self._status.set(PlannerStatus.INVALID_INPUT, "robot_pose has a NaN or infinite value")
            return
        with self._lock:
            self._start = (x, y, th)
            now = self.get_clock().now().nanoseconds * 1e-9
            plan = self._plan
            if plan is None or not plan.ok:
                # Nothing valid to follow: try again, but not on every pose.
                if now - self._last_replan >= float(self._param("min_replan_interval")):
                    self._replan("robot pose (no valid plan yet)")
                return
            if now - self._last_replan < float(self._param("min_replan_interval")):
                return
            tol = float(self._param("corridor_tolerance"))
            # Distance outside the union of the sets: the least over the sets (<= 0 inside one).
            away = min((-s.margin((x, y)) for s in plan.feasible_sets), default=math.inf)
            if away > tol:
                self._replan(f"robot left the corridor by {away:.3f} m")
                return
            needs = getattr(self._planner, "needs_replan", None)
            request = self._request()
            if request is not None and callable(needs) and needs(request):
                self._replan("the planner asked to replan (new map data)")

    def _on_replan_request(self, msg: PlannerStatus) -> None:
        """A follower (the rhc_planner) cannot follow the current plan: replan from the latest
        pose, at most once per ``min_replan_interval``.

        Why: the pose-driven triggers (the corridor, the unknown planner's new cell or new map
        data) never fire for a robot that stands still inside its sets, yet a stopped
        non-reversing robot facing a set's edge cannot move on with the plan it has; a plan
        built from where it stands can. The request's node and message go into the status
        of the plan it produced, so the trail reads: rhc_planner stuck (why) -> plan N.
        """
        with self._lock:
            now = self.get_clock().now().nanoseconds * 1e-9
            who = msg.node or "a follower"
            if now - self._last_replan < float(self._param("min_replan_interval")):
                self.get_logger().info(f"replan request from {who} within min_replan_interval")
                return
            self._replan(f"{who} asked: {msg.message}")

    # ----- planning -----------------------------------------------------------------------
    def _request(self) -> PlanRequest | None:
        if self._start is None or self._goal is None:
            return None
        if self._world_field is not None:
            field = self._world_field
        else:
            fs = list(self._param("field_size"))
            field = (float(fs[0]), float(fs[1]))
        robot = self._world_robot or Robot()
        if self._world_robot is None or self._radius_override is not None:
            radius = self._radius_override
            robot = Robot(
                radius=float(self._param("robot_radius")) if radius is None else radius,
                wheel_radius=robot.wheel_radius,
                wheel_separation=robot.wheel_separation,
                max_wheel_speed=robot.max_wheel_speed,
                min_wheel_speed=robot.min_wheel_speed,
            )
        return PlanRequest(
            field_size=field,
            robot=robot,
            obstacles=list(self._obstacles),
            start=self._start,
            goal=self._goal,
            obstacle_ids=list(self._obstacle_ids),
        )

    def _replan(self, why: str) -> None:
        """Plan now; publish on success, report otherwise (the lock is held by the caller)."""
        with self._lock:
            self._last_replan = self.get_clock().now().nanoseconds * 1e-9
            if self._planner is None:
                return
            if self._start is None:
                self._status.set(PlannerStatus.NO_POSE, "waiting for robot_pose")
                return
            if self._goal is None:
                self._status.set(PlannerStatus.NO_GOAL, "waiting for goal_pose")
                return
            if not self._have_map:
                self._status.set(
                    PlannerStatus.NO_PLAN,
                    "waiting for obstacles (no world_file and no obstacles message yet)",
                )
                return
            request = self._request()
            assert request is not None
            try:
                plan = self._planner.plan(request)
            except (HierplanError, ValueError, ArithmeticError) as exc:
                self._status.set(PlannerStatus.INVALID_INPUT, f"planning failed: {exc}")
                return
            if plan.status == STATUS_OK:
                self._plan = plan
                self._publish(plan)
                note = str(getattr(self._planner, "last_note", "") or "")
                self._status.set(
                    PlannerStatus.OK,
                    f"plan {self._plan_id} ({why}): {len(plan.feasible_sets)} sets, path "
                    f"{plan.path_length:.3f} m, {plan.timing_ms.get('total', 0.0):.1f} ms"
                    + (f"; {note}" if note else ""),
                )
            elif plan.status == STATUS_UNREACHABLE:
                self._plan = plan
                self._publish(plan)
                self._status.set(PlannerStatus.UNREACHABLE, plan.message)
            else:
                self._status.set(
                    PlannerStatus.INVALID_INPUT,
                    f"{plan.message}; keeping the last valid plan",
                )

    def _publish(self, plan: GlobalPlan) -> None:
        self._plan_id += 1
        stamp = self.get_clock().now().to_msg()
        msg = FeasibleSetArray()
        msg.header.stamp = stamp
        msg.header.frame_id = FRAME
        msg.plan_id = self._plan_id
        msg.planner = self._planner_name
        msg.sets = [polygon_to_msg(s, i) for i, s in enumerate(plan.feasible_sets)]
        from geometry_msgs.msg import Point

        msg.waypoints = [Point(x=float(x), y=float(y), z=0.0) for x, y in plan.waypoints]
        msg.status = FeasibleSetArray.STATUS_OK if plan.ok else FeasibleSetArray.STATUS_UNREACHABLE
        self._sets_pub.publish(msg)

        path = Path()
        path.header.stamp = stamp
        path.header.frame_id = FRAME
        wp = plan.waypoints
        for i in range(wp.shape[0]):
            j = min(i + 1, wp.shape[0] - 1)
            k = j - 1 if j > 0 else 0
            d = wp[j] - wp[k]
            heading = math.atan2(d[1], d[0]) if np.any(d) else 0.0
            path.poses.append(pose_stamped(wp[i, 0], wp[i, 1], heading, stamp, FRAME))
        self._path_pub.publish(path)
        self._marker_pub.publish(self._markers(plan, stamp))

    def _markers(self, plan: GlobalPlan, stamp: Any) -> MarkerArray:
        from geometry_msgs.msg import Point

        out = MarkerArray()
        clear = Marker()
        clear.header.stamp = stamp
        clear.header.frame_id = FRAME
        clear.action = Marker.DELETEALL
        out.markers.append(clear)
        for i, s in enumerate(plan.feasible_sets):
            m = Marker()
            m.header.stamp = stamp
            m.header.frame_id = FRAME
            m.ns = "feasible_sets"
            m.id = i
            m.type = Marker.LINE_STRIP
            m.action = Marker.ADD
            m.pose.orientation.w = 1.0
            m.scale.x = 0.01
            hue = (0.15 * i) % 1.0
            m.color.r, m.color.g, m.color.b, m.color.a = float(hue), 0.6, float(1.0 - hue), 1.0
            loop = [*s.vertices, s.vertices[0]]
            m.points = [Point(x=float(x), y=float(y), z=0.0) for x, y in loop]
            out.markers.append(m)
        if plan.waypoints.shape[0] >= 2:
            m = Marker()
            m.header.stamp = stamp
            m.header.frame_id = FRAME
            m.ns = "global_path"
            m.id = 0
            m.type = Marker.LINE_STRIP
            m.action = Marker.ADD
            m.pose.orientation.w = 1.0
            m.scale.x = 0.02
            m.color.r, m.color.g, m.color.b, m.color.a = 0.1, 0.3, 0.9, 1.0
            m.points = [Point(x=float(x), y=float(y), z=0.0) for x, y in plan.waypoints]
            out.markers.append(m)
        return out


def main(args: list[str] | None = None) -> None:
    """Entry point: ``ros2 run hierplan_global global_planner``."""
    # Single-threaded: every callback but the parameter services shares one mutually exclusive
    # group, so a multi-threaded executor only answered parameter requests during a plan, at
    # the CPU cost of its spin loop for every pose.
    run_node(GlobalPlannerNode, args, threads=1)


if __name__ == "__main__":
    main()
