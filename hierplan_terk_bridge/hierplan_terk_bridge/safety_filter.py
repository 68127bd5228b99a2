"""Node ``safety_filter``: the last-line safety filter between ``wheel_speeds`` and the bridge.

Every decision (prediction over the braking horizon, limiting or stopping, stale and missing
inputs, one commander) is made by :class:`hierplan.safety.SafetyFilter`; this node converts
messages, owns the parameters and runs the re-check timer.

Subscribes ``wheel_speeds`` (hierplan_msgs/WheelSpeeds, the follower's commands),
``robot_pose`` (geometry_msgs/PoseStamped) and ``obstacles`` (hierplan_msgs/ObstacleArray,
latched). Publishes ``wheel_speeds_safe`` (hierplan_msgs/WheelSpeeds: each command as it
passed, limited or stopped, with the input's header; and a lowered command from the re-check
timer, stamped with the node clock) and ``planner_status`` (hierplan_msgs/PlannerStatus). The
bridge takes its commands from ``wheel_speeds_safe`` when the graph runs the filter
(``terk_bridge`` remapped ``wheel_speeds:=wheel_speeds_safe``).
"""

from __future__ import annotations

from typing import Any

from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from hierplan.errors import HierplanError
from hierplan.ros.convert import pose_to_xytheta, stamp_to_seconds
from hierplan.ros.node import StatusPublisher, run_node
from hierplan.ros.qos import COMMAND, LATCHED, POSE
from hierplan.ros.status import status_code
from hierplan.safety import FilterConfig, FilterOutput, SafetyFilter
from hierplan.world import Robot
from hierplan_msgs.msg import ObstacleArray, WheelSpeeds

__all__ = ["SafetyFilterNode", "main"]

_R = Robot()
_C = FilterConfig()


def _f(lo: float, hi: float) -> dict[str, Any]:
    return {"floating_point_range": [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]}


#: name, default, description, descriptor extras. Robot and field: read only (set at start).
PARAMS: list[tuple[str, Any, str, dict[str, Any]]] = [
    ("robot_radius", _R.radius, "the robot's bare disc radius, m", {"read_only": True}),
    ("wheel_radius", _R.wheel_radius, "wheel radius, m", {"read_only": True}),
    ("wheel_separation", _R.wheel_separation, "wheel separation, m", {"read_only": True}),
    ("max_wheel_speed", _R.max_wheel_speed, "largest rim speed, m/s", {"read_only": True}),
    ("min_wheel_speed", _R.min_wheel_speed, "smallest rim speed, m/s", {"read_only": True}),
    ("field_size", [3.6576, 2.4384], "field width, height, m", {"read_only": True}),
    ("safety_distance", _C.safety_distance, "clearance kept over the horizon, m", _f(0.0, 1.0)),
    ("latency", _C.latency, "output -> motors, upper bound on the node clock, s", _f(0.0, 1.0)),
    ("pose_lag", _C.pose_lag, "pose shows the robot up to this before its stamp, s", _f(0.0, 1.0)),
    ("hold_time", _C.hold_time, "a command assumed in force before braking, s", _f(0.0, 2.0)),
    (
        "gap_window",
        _C.gap_window,
        "gaps between decisions stretch the hold this far back, s",
        _f(0.0, 10.0),
    ),
    ("deceleration", _C.deceleration, "each wheel's ramp, m/s^2", _f(1e-3, 100.0)),
    ("pose_timeout", _C.pose_timeout, "an older pose stops the robot, s", _f(1e-3, 10.0)),
    ("command_timeout", _C.command_timeout, "re-check a command this long, s", _f(1e-3, 10.0)),
    ("release", _C.release, "extra clearance after an intervention, m", _f(0.0, 1.0)),
    ("rate", 50.0, "re-check timer, Hz; read at start", {"read_only": True, **_f(0.5, 500.0)}),
]
#: The parameters that are fields of :class:`FilterConfig`.
CONFIG = ("safety_distance", "latency", "pose_lag", "hold_time", "gap_window", "deceleration",
          "pose_timeout", "command_timeout", "release")  # fmt: skip


class SafetyFilterNode(Node):
    """The safety filter node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("safety_filter")
        for name, default, text, extra in PARAMS:
            self.declare_parameter(name, default, ParameterDescriptor(description=text, **extra))
        p = self.get_parameter
        robot = Robot(
            radius=p("robot_radius").value,
            wheel_radius=p("wheel_radius").value,
            wheel_separation=p("wheel_separation").value,
            max_wheel_speed=p("max_wheel_speed").value,
            min_wheel_speed=p("min_wheel_speed").value,
        )
        w, h = (float(v) for v in p("field_size").value)
        self._exec = SafetyFilter(robot, (w, h), self._config({}))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._status = StatusPublisher(self)
        self._pub = self.create_publisher(WheelSpeeds, "wheel_speeds_safe", COMMAND)
        self._sub = self.create_subscription(WheelSpeeds, "wheel_speeds", self._on_command, COMMAND)
        self.create_subscription(PoseStamped, "robot_pose", self._on_pose, POSE)
        self.create_subscription(ObstacleArray, "obstacles", self._on_obstacles, LATCHED)
        self.create_timer(1.0 / p("rate").value, self._on_timer)
        self._report()

    # ----- parameters ---------------------------------------------------------------------------

    def _config(self, changes: dict[str, Any]) -> FilterConfig:
        return FilterConfig(**{n: changes.get(n, self.get_parameter(n).value) for n in CONFIG})

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        try:
            self._config({q.name: q.value for q in params})
        except (HierplanError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        self._exec.config = self._config({})

    # ----- messages -----------------------------------------------------------------------------

    def _now(self) -> float:
        return float(self.get_clock().now().nanoseconds) * 1e-9

    def _on_pose(self, msg: PoseStamped) -> None:
        x, y, th = pose_to_xytheta(msg)
        stamp = stamp_to_seconds(msg.header.stamp)
        self._warn(self._exec.on_pose(x, y, th, stamp, frame=msg.header.frame_id))

    def _on_obstacles(self, msg: ObstacleArray) -> None:
        polys = [[(v.x, v.y) for v in o.vertices] for o in msg.obstacles]
        ids = [int(o.id) for o in msg.obstacles]
        bound = float(msg.outline_bound)
        self._warn(self._exec.on_obstacles(polys, ids, bound, frame=msg.header.frame_id))

    def _on_command(self, msg: WheelSpeeds) -> None:
        count = self._sub.get_publisher_count()
        out = self._exec.on_command(float(msg.left), float(msg.right), self._now(), count)
        self._publish(out, msg.header)

    def _on_timer(self) -> None:
        out = self._exec.tick(self._now())
        if out is not None:
            header = WheelSpeeds().header
            header.stamp = self.get_clock().now().to_msg()
            self._publish(out, header)
        self._report()

    def _publish(self, out: FilterOutput, header: Any) -> None:
        self._pub.publish(WheelSpeeds(header=header, left=out.left, right=out.right))
        if out.changed:
            self.get_logger().warning(
                f"wheel_speeds {out.kind} (scale {out.scale:.2f}): {out.message}",
                throttle_duration_sec=1.0,
            )
        self._report()

    def _warn(self, problem: str | None) -> None:
        if problem is not None:
            self.get_logger().warning(problem, throttle_duration_sec=1.0)

    def _report(self) -> None:
        code, message = self._exec.status
        self._status.set(status_code(code), message)


def _factory() -> SafetyFilterNode:
    try:
        return SafetyFilterNode()
    except (HierplanError, InvalidParameterValueException, TypeError, ValueError) as exc:
        import rclpy.logging

        rclpy.logging.get_logger("safety_filter").fatal(f"bad parameter: {exc}")
        raise SystemExit(2) from exc


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run hierplan_terk_bridge safety_filter``."""
    # One default callback group: nothing to overlap, so the single-threaded executor.
    run_node(_factory, args, threads=1)
