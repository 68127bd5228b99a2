"""Node ``global_planner``: convex feasible sets and a global path (paper Sec. III.A, III.B.1).

A thin adapter around :class:`hierplan.planning.executive.GlobalExecutive`, which makes every
decision (when to plan, what to publish, what to report; see its module docstring). This node
declares the parameters, converts messages, and publishes the executive's output.

Inputs: ``obstacles`` (hierplan_msgs/ObstacleArray, LATCHED), ``robot_pose`` (PoseStamped,
POSE), ``goal_pose`` (PoseStamped, LATCHED), ``replan_request`` (hierplan_msgs/PlannerStatus,
COMMAND: a stuck follower), all in frame ``map`` (another frame is refused, INVALID_INPUT).
With ``world_file`` (a path or a bundled world name) the field, the bare robot, obstacles,
start and goal come from that static map (with moving obstacles: the field at world time 0,
the obstacles present then, where they are then); the topics still override them. Without it
nothing is planned before the first ``obstacles`` message (status NO_PLAN "waiting for
obstacles").

Outputs: ``feasible_sets`` (hierplan_msgs/FeasibleSetArray, LATCHED), ``global_path``
(nav_msgs/Path), ``feasible_set_markers`` (visualization_msgs/MarkerArray) and
``planner_status`` (codes through :mod:`hierplan.ros.status`).

The robot is planned for ``robot_radius`` (the BARE radius; the world file's when
``world_file`` is set, unless set at run time) plus ``safety_margin``; a pose inside the margin
gets a plan back into the configuration space.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import threading
from typing import Any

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
from visualization_msgs.msg import MarkerArray

from hierplan.errors import HierplanError
from hierplan.faults import single_source_problem
from hierplan.planning import (
    DEFAULT_TOLERANCE,
    METHODS,
    GlobalExecutive,
    GlobalExecutiveConfig,
    GlobalOutput,
    GlobalPlan,
    available_planners,
)
from hierplan.ros.convert import points_array, pose_to_xytheta
from hierplan.ros.node import StatusPublisher, run_node
from hierplan.ros.qos import COMMAND, LATCHED, POSE
from hierplan.ros.status import status_code
from hierplan.status import Status
from hierplan.world import SAFETY_MARGIN, Robot, World, load_world
from hierplan_global.plan_msgs import plan_messages
from hierplan_msgs.msg import FeasibleSetArray, ObstacleArray, PlannerStatus

# The unknown-map planner registers itself as "unknown" when hierplan.grid is imported.
with contextlib.suppress(ImportError):
    import hierplan.grid  # noqa: F401

__all__ = ["GlobalPlannerNode", "main"]

MODES = ("known", "unknown")


def _f(lo: float, hi: float) -> dict[str, Any]:
    return {"floating_point_range": [FloatingPointRange(from_value=lo, to_value=hi)]}


def _i(lo: int, hi: int, step: int = 1) -> dict[str, Any]:
    return {"integer_range": [IntegerRange(from_value=lo, to_value=hi, step=step)]}


#: name -> (default, range, description); ``mode`` and ``world_file`` are read at start.
PARAMETERS: dict[str, tuple[Any, dict[str, Any], str]] = {
    "mode": ("known", {}, "global planner: known | unknown"),
    "world_file": ("", {}, "static map (world YAML path or bundled name); empty: topics"),
    "method": ("funnel", {}, "known mode: channel search, funnel | centroid"),
    "robot_radius": (Robot().radius, _f(0.001, 2.0), "BARE robot radius, m (else world file's)"),
    "safety_margin": (SAFETY_MARGIN, _f(0.0, 1.0), "planned radius = robot_radius + this, m"),
    "field_size": ([3.6576, 2.4384], {}, "field [0,w] x [0,h], m, when no world_file"),
    "approximation_tolerance": (DEFAULT_TOLERANCE, _f(1e-4, 0.1), "grown obstacles' excess, m"),
    "corridor_tolerance": (0.05, _f(0.0, 5.0), "replan when this far outside the sets, m"),
    "min_replan_interval": (0.5, _f(0.0, 60.0), "least time between pose/request replans, s"),
    "sensor_horizon": (10, _i(1, 1000), "unknown mode: sensed half-square, cells"),
    "grid_resolution": (0.05, _f(0.001, 1.0), "unknown mode: grid cell side, m"),
    "connectivity": (8, _i(4, 8, 4), "unknown mode: grid connectivity, 4 or 8"),
    "algorithm": ("dstar-lite", {}, "unknown mode: dstar-lite | lpastar | astar"),
}
_READ_ONLY = ("mode", "world_file")
#: Per mode: parameter -> the planner's option.
_OPTIONS = {
    "known": {"method": "method", "approximation_tolerance": "tolerance"},
    "unknown": {
        "sensor_horizon": "sensor_horizon",
        "grid_resolution": "grid_resolution",
        "connectivity": "connectivity",
        "algorithm": "algorithm",
        "approximation_tolerance": "tolerance",
    },
}


def _check(prm: Parameter) -> str:
    """Why ``prm`` is refused ("" if fine; ranges are enforced by the descriptors)."""
    v = prm.value
    if prm.name == "method" and v not in METHODS:
        return f"method must be one of {', '.join(METHODS)}"
    if prm.name == "mode" and v not in MODES:
        return f"mode must be one of {', '.join(MODES)}"
    if prm.name == "field_size":
        vals = list(v) if v is not None else []
        if len(vals) != 2 or not all(isinstance(x, float | int) and 0 < x < math.inf for x in vals):
            return "field_size must be two positive numbers [w, h]"
    if prm.name == "algorithm" and (not isinstance(v, str) or not v):
        return "algorithm must be a name"
    return ""


class GlobalPlannerNode(Node):
    """The global planner node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("global_planner")
        for name, (default, rng, text) in PARAMETERS.items():
            ro = name in _READ_ONLY
            desc = ParameterDescriptor(description=text, read_only=ro, **rng)
            self.declare_parameter(name, default, desc)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._post_set_parameters)
        self._lock = threading.Lock()
        self._pending: set[str] = set()
        self._radius_set = False  # robot_radius set at run time: overrides the world file's
        self._status = StatusPublisher(self)
        self._sets_pub = self.create_publisher(FeasibleSetArray, "feasible_sets", LATCHED)
        self._path_pub = self.create_publisher(Path, "global_path", LATCHED)
        self._marker_pub = self.create_publisher(MarkerArray, "feasible_set_markers", LATCHED)
        self._world: World | None = None
        world_file = str(self._p("world_file"))
        if world_file:
            try:
                self._world = load_world(world_file).at(0.0)
                self.get_logger().info(
                    f"static map {self._world.name!r}: {len(self._world.obstacles)} obstacles"
                )
            except HierplanError as exc:
                self._status.set(status_code(Status.INVALID_INPUT), f"world_file: {exc}")
        self._ex: GlobalExecutive | None = None
        self._build()
        group = MutuallyExclusiveCallbackGroup()
        for msg_type, topic, callback, qos in (
            (ObstacleArray, "obstacles", self._on_obstacles, LATCHED),
            (PoseStamped, "robot_pose", self._on_pose, POSE),
            (PoseStamped, "goal_pose", self._on_goal, LATCHED),
            (PlannerStatus, "replan_request", self._on_replan_request, COMMAND),
        ):
            self.create_subscription(msg_type, topic, callback, qos, callback_group=group)
        self.create_timer(0.2, self._apply_pending, callback_group=group)
        self.create_timer(2.0, self._status.republish, callback_group=group)

    # ----- parameters -> executive settings -------------------------------------------------
    def _p(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _settings(self) -> dict[str, Any]:
        w = self._world
        base = w.robot if w is not None else Robot()
        use_param = w is None or self._radius_set
        fs = list(self._p("field_size"))
        mode = str(self._p("mode"))
        return {
            "config": GlobalExecutiveConfig(
                corridor_tolerance=float(self._p("corridor_tolerance")),
                min_replan_interval=float(self._p("min_replan_interval")),
            ),
            "field_size": w.field_size if w is not None else (float(fs[0]), float(fs[1])),
            "robot": dataclasses.replace(base, radius=float(self._p("robot_radius")))
            if use_param
            else base,
            "safety_margin": float(self._p("safety_margin")),
            "planner_options": {key: self._p(name) for name, key in _OPTIONS[mode].items()},
        }

    def _build(self) -> None:
        mode, s, w = str(self._p("mode")), self._settings(), self._world
        try:
            self._ex = GlobalExecutive(
                mode, s["config"], s["field_size"], s["robot"], s["safety_margin"],
                static_obstacles=None if w is None else w.obstacles,
                start=None if w is None else w.start,
                goal=None if w is None else w.goal,
                static_obstacle_ids=() if w is None else w.obstacle_ids,
                planner_options=s["planner_options"],
            )  # fmt: skip
        except HierplanError as exc:
            registered = ", ".join(available_planners()) or "none"
            self._status.set(
                status_code(Status.INVALID_INPUT),
                f"planner {mode!r} not available: {exc} (registered: {registered})",
            )
            return
        self.get_logger().info(f"planner {self._ex.planner_name}")
        self._emit(self._ex.on_start(self._now()))

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for prm in params:
            reason = _check(prm)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _post_set_parameters(self, params: list[Parameter]) -> None:
        # Applied from a timer: planning inside the parameter service would block it.
        with self._lock:
            self._pending.update(p.name for p in params)
            self._radius_set = self._radius_set or any(p.name == "robot_radius" for p in params)

    def _apply_pending(self) -> None:
        with self._lock:
            changed, self._pending = sorted(self._pending), set()
        if not changed:
            return
        if self._ex is None:
            self._build()
            return
        s = self._settings()
        if not set(changed) & set(_OPTIONS[str(self._p("mode"))]):
            del s["planner_options"]  # the planner keeps what it learned
        self._emit(
            self._ex.reconfigure(self._now(), why=f"parameters changed: {', '.join(changed)}", **s)
        )

    # ----- messages -> events ---------------------------------------------------------------
    def _on_obstacles(self, msg: ObstacleArray) -> None:
        if self._ex is not None:
            # The map comes from one localiser: while a second publisher is matched, every
            # obstacle list is refused and the last map kept (a stranger's empty field would
            # otherwise be planned through).
            stranger = single_source_problem(
                "obstacles", self.count_publishers("obstacles"), "localiser"
            )
            if stranger:
                self._emit(self._ex.reject("obstacles", stranger))
                return
            loops = [points_array(m.vertices) for m in msg.obstacles]
            ids = [int(m.id) for m in msg.obstacles]
            now, bound, frame = self._now(), float(msg.outline_bound), msg.header.frame_id
            self._emit(self._ex.on_obstacles(loops, ids, now, outline_bound=bound, frame=frame))

    def _on_goal(self, msg: PoseStamped) -> None:
        if self._ex is not None:
            x, y, _ = pose_to_xytheta(msg)
            self._emit(self._ex.on_goal((x, y), self._now(), frame=msg.header.frame_id))

    def _on_pose(self, msg: PoseStamped) -> None:
        if self._ex is not None:
            xyt = pose_to_xytheta(msg)
            self._emit(self._ex.on_pose(xyt, self._now(), frame=msg.header.frame_id))

    def _on_replan_request(self, msg: PlannerStatus) -> None:
        if self._ex is not None:
            self._emit(self._ex.on_replan_request(msg.node, msg.message, self._now()))

    # ----- output -> messages ---------------------------------------------------------------
    def _emit(self, out: GlobalOutput) -> None:
        if out.plan is not None:
            self._publish(out.plan, out.plan_id)
        if out.status is not None:
            self._status.set(status_code(out.status), out.message)
        elif out.message:
            self.get_logger().info(out.message, throttle_duration_sec=5.0)

    def _publish(self, plan: GlobalPlan, plan_id: int) -> None:
        assert self._ex is not None
        sets, path, markers = plan_messages(
            plan, plan_id, self._ex.planner_name, self.get_clock().now().to_msg()
        )
        self._sets_pub.publish(sets)
        self._path_pub.publish(path)
        self._marker_pub.publish(markers)


def main(args: list[str] | None = None) -> None:
    """Entry point: ``ros2 run hierplan_global global_planner``."""
    # Single-threaded: every callback but the parameter services shares one mutually exclusive
    # group, so a multi-threaded executor would only cost CPU in its spin loop.
    run_node(GlobalPlannerNode, args, threads=1)


if __name__ == "__main__":
    main()
