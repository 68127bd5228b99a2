"""Node ``rhc_planner``: the receding-horizon B-spline planner (paper Sec. III.B.2-4).

Every decision lives in the ROS-free :class:`hierplan.trajectory.Follower` (when to solve or
skip, stale poses, the end-of-trajectory stop, stuck detection, the recovery pivot, replan
requests); this node converts messages, holds the parameters and runs the threads.

Subscribes ``feasible_sets`` (hierplan_msgs/FeasibleSetArray, latched) and ``robot_pose``
(geometry_msgs/PoseStamped). Publishes ``trajectory`` (hierplan_msgs/BSplineTrajectory, each
solve), ``wheel_speeds`` (hierplan_msgs/WheelSpeeds, at ``command_rate`` Hz on the node clock
and at once after each solve; stamped with the stamp of the pose the followed trajectory was
solved from, or the node clock for a stop without one), ``replan_request``
(hierplan_msgs/PlannerStatus, when the follower is stuck) and ``planner_status``.

Threads: the solves run in the node's own solver thread, woken by each new pose and by the
``period`` timer; the subscriptions and the command timer run on a single-threaded executor
beside it (CasADi releases the GIL while it solves), so a solve never starves the pose
subscription or the commands and two solves never overlap. An unexpected error in the solver
thread stops the wheels and is raised in the executor, so the process fails as it would from
a callback.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.node import Node

from hierplan.errors import HierplanError
from hierplan.faults import single_source_problem
from hierplan.ros.convert import (
    msg_to_polygon,
    pose_to_xytheta,
    stamp_to_seconds,
    trajectory_to_msg,
)
from hierplan.ros.node import StatusPublisher, run_node
from hierplan.ros.qos import COMMAND, LATCHED, POSE, TRAJECTORY
from hierplan.ros.status import status_code
from hierplan.status import Status
from hierplan.trajectory import (
    Follower,
    FollowerConfig,
    FollowerOutput,
    PlannerState,
    RHCConfig,
    Trigger,
    WheelCommand,
)
from hierplan.trajectory.ocp import QP_SOLVERS, SOLVERS, OCPConfig
from hierplan.world import Robot
from hierplan_msgs.msg import BSplineTrajectory, FeasibleSetArray, PlannerStatus, WheelSpeeds

_F = FollowerConfig()
#: The FeasibleSetArray status values the message defines.
_PLAN_STATUSES = (
    FeasibleSetArray.STATUS_OK,
    FeasibleSetArray.STATUS_UNREACHABLE,
    FeasibleSetArray.STATUS_INVALID_INPUT,
    FeasibleSetArray.STATUS_NO_PLAN,
)
_RANGES: dict[str, tuple[float, float, float, str]] = {
    # name: (default, min, max, description)
    "horizon": (4.0, 0.5, 20.0, "OCP horizon T, s (paper: 4 known map, 5 unknown)"),
    "period": (0.1, 0.02, 2.0, "re-planning period dT, s"),
    "min_solve_interval": (_F.min_solve_interval, 0.0, 2.0, "poses sooner after a solve are skipped, s"),
    "command_rate": (50.0, 1.0, 200.0, "wheel command rate, Hz"),
    "max_wheel_speed": (0.1524, 0.01, 2.0, "maximum wheel rim speed, m/s"),
    "min_wheel_speed": (0.0, 0.0, 2.0, "minimum wheel rim speed, m/s (0: no reversing)"),
    "wheel_separation": (0.1397, 0.01, 2.0, "distance between the wheels, m"),
    "max_wheel_acceleration": (Robot().max_wheel_acceleration, 0.01, 20.0, "rim acceleration the motors follow (at most their ramp), m/s^2"),
    "goal_tolerance": (0.05, 0.005, 1.0, "goal reached within this distance, m"),
    "pose_timeout": (_F.pose_timeout, 0.02, 30.0, "stop when no pose arrived for this long, s"),
    "brake_after": (_F.brake_after, 0.0, 30.0, "brake along the trajectory when no pose arrived for this long, s; 0 off"),
    "waypoint_tolerance": (0.0, 0.0, 1.0, "waypoint simplification tolerance, m; 0 keeps all"),
    "stuck_time": (_F.stuck_time, 0.0, 30.0, "stopped with every solve failing this long: recover, s; 0 never"),
    "pivot_speed": (_F.pivot_speed, 0.005, 2.0, "rim speed of the moving wheel in a recovery pivot, m/s"),
    "waypoint_lookahead": (0.0, 0.0, 5.0, "first target at least this far along the path, m"),
    "jump_slack": (_F.jump_slack, 0.0, 10.0, "a pose jump beyond reach + this is suspect, m; 0 off"),
    "retry_interval": (_F.retry_interval, 0.0, 10.0, "stuck at rest: solve again at most this often, s"),
}  # fmt: skip

_SOLVER_STATUS = {
    PlannerState.OK: BSplineTrajectory.SOLVER_OK,
    PlannerState.FALLBACK: BSplineTrajectory.SOLVER_FALLBACK,
    PlannerState.STOPPING: BSplineTrajectory.SOLVER_STOPPING,
}


class RhcPlannerNode(Node):
    """The rhc_planner node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("rhc_planner")
        for name, (default, lo, hi, text) in _RANGES.items():
            self.declare_parameter(name, default, ParameterDescriptor(
                description=text, type=ParameterType.PARAMETER_DOUBLE,
                floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)],
            ))  # fmt: skip
        self.declare_parameter("solve_on_pose", True, ParameterDescriptor(
            description="solve as soon as a new robot_pose arrives (off: every period only)",
            type=ParameterType.PARAMETER_BOOL,
        ))  # fmt: skip
        for name, default, text in (
            ("solver", OCPConfig().solver, f"NLP solver of the warm steps: {', '.join(SOLVERS)}"),
            ("qp_solver", OCPConfig().qp_solver, f"QP solver of the SQP: {', '.join(QP_SOLVERS)}"),
        ):
            self.declare_parameter(name, default, ParameterDescriptor(
                description=text, type=ParameterType.PARAMETER_STRING))  # fmt: skip
        self.declare_parameter("sqp_max_iter", OCPConfig().sqp_max_iter, ParameterDescriptor(
            description="SQP iteration limit per solve (uncertified plans go to IPOPT)",
            type=ParameterType.PARAMETER_INTEGER,
            integer_range=[IntegerRange(from_value=1, to_value=100, step=1)],
        ))  # fmt: skip
        self.add_on_set_parameters_callback(self._on_params)
        self.status = StatusPublisher(self)
        self.status.set(PlannerStatus.NO_PLAN, "building the solvers (warm-up)")
        self.follower: Follower | None = None
        self._rebuild = True
        self.create_subscription(FeasibleSetArray, "feasible_sets", self._on_sets, LATCHED)
        self.create_subscription(PoseStamped, "robot_pose", self._on_pose, POSE)
        self._traj_pub = self.create_publisher(BSplineTrajectory, "trajectory", TRAJECTORY)
        self._cmd_pub = self.create_publisher(WheelSpeeds, "wheel_speeds", COMMAND)
        self._replan_pub = self.create_publisher(PlannerStatus, "replan_request", COMMAND)
        self._pending_plan: FeasibleSetArray | None = None
        self._plan_lock = threading.Lock()
        self._last_wheels = (0.0, 0.0)
        # The solver thread waits for a wake-up: a new pose or the period timer's tick.
        self._wake_cv = threading.Condition()
        self._wakes: set[Trigger] = set()
        self._closing = False
        self._solve_timer = self.create_timer(self._p("period"), lambda: self._wake(Trigger.PERIOD))
        self._cmd_timer = self.create_timer(1.0 / self._p("command_rate"), self._on_command)
        self._solver_error: BaseException | None = None
        self._error_gc = self.create_guard_condition(self._raise_solver_error)
        self._solver = threading.Thread(target=self._solver_loop, name="rhc_solver", daemon=True)
        self._solver.start()

    # -- parameters ----------------------------------------------------------------------------

    def _p(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _on_params(self, params: list[Any]) -> SetParametersResult:
        cur = {n: self._p(n) for n in (*_RANGES, "solver", "qp_solver")}
        cur.update({p.name: p.value for p in params})
        if cur["solver"] not in SOLVERS:
            return SetParametersResult(
                successful=False, reason=f"solver must be one of {', '.join(SOLVERS)}"
            )
        if cur["qp_solver"] not in QP_SOLVERS:
            return SetParametersResult(
                successful=False, reason=f"qp_solver must be one of {', '.join(QP_SOLVERS)}"
            )
        if cur["min_wheel_speed"] > cur["max_wheel_speed"]:
            return SetParametersResult(
                successful=False, reason="min_wheel_speed must not exceed max_wheel_speed"
            )
        if cur["period"] >= cur["horizon"]:
            return SetParametersResult(successful=False, reason="period must be below horizon")
        self._rebuild = True  # applied by the solver thread before its next decision
        return SetParametersResult(successful=True)  # fmt: skip

    def _config(self) -> tuple[Robot, FollowerConfig]:
        p = self._p
        robot = Robot(
            wheel_separation=p("wheel_separation"),
            max_wheel_speed=p("max_wheel_speed"),
            min_wheel_speed=p("min_wheel_speed"),
            max_wheel_acceleration=p("max_wheel_acceleration"),
        )
        ocp = OCPConfig(horizon=p("horizon"), solver=p("solver"), qp_solver=p("qp_solver"),
                        sqp_max_iter=p("sqp_max_iter"))  # fmt: skip
        rhc = RHCConfig(period=p("period"), goal_tolerance=p("goal_tolerance"), ocp=ocp)
        names = ("min_solve_interval", "pose_timeout", "stuck_time", "pivot_speed",
                 "waypoint_tolerance", "waypoint_lookahead", "jump_slack", "retry_interval",
                 "brake_after")  # fmt: skip
        rules = {n: float(p(n)) for n in names}
        return robot, FollowerConfig(rhc=rhc, solve_on_pose=bool(p("solve_on_pose")), **rules)

    def _apply_params(self) -> None:
        """(Re)build the follower from the parameters (solver thread; ~2 s of CPU)."""
        self._rebuild = False
        robot, cfg = self._config()
        t0 = time.monotonic()
        try:
            cfg.validate()
        except HierplanError as exc:
            self._report(Status.INVALID_INPUT, f"parameters: {exc}")
            return
        if self.follower is None:
            follower = Follower(robot, cfg)
            follower.warm_up()
            with self._plan_lock:
                self.follower = follower
                pending, self._pending_plan = self._pending_plan, None
            if pending is not None:
                self._on_sets(pending)
        elif cfg.rhc == self.follower.config.rhc and robot == self.follower.robot:
            self.follower.reconfigure(robot, cfg, keep_planner=True)
        else:
            self.follower.reconfigure(robot, cfg)
            self.follower.warm_up()
        self.get_logger().info(f"follower configured in {time.monotonic() - t0:.1f} s")
        if abs(self._solve_timer.timer_period_ns * 1e-9 - cfg.rhc.period) > 1e-9:
            self._solve_timer.cancel()
            self._solve_timer = self.create_timer(
                cfg.rhc.period, lambda: self._wake(Trigger.PERIOD)
            )

    # -- inputs --------------------------------------------------------------------------------

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_pose(self, msg: PoseStamped) -> None:
        follower = self.follower
        if follower is None:
            return
        due = follower.on_pose(pose_to_xytheta(msg), stamp_to_seconds(msg.header.stamp),
                               self._now(), tag=msg.header.stamp,
                               frame=msg.header.frame_id)  # fmt: skip
        self._report(*follower.status)
        if due:
            self._wake(Trigger.POSE)

    def _on_sets(self, msg: FeasibleSetArray) -> None:
        with self._plan_lock:
            follower = self.follower
            if follower is None:
                self._pending_plan = msg  # taken once the solvers are built
                return
        # A plan comes from one global planner: while a second publisher is matched, every
        # plan is refused and the last valid one followed (a stranger's plan, wrong or
        # "no path", cannot replace it).
        stranger = single_source_problem(
            "feasible_sets", self.count_publishers("feasible_sets"), "global planner"
        )
        if stranger:
            self._publish(follower.reject("feasible_sets", stranger))
            return
        if msg.status not in _PLAN_STATUSES:
            self._publish(follower.reject("feasible_sets", f"undefined status {msg.status}"))
            return
        refused = follower.screen_plan(
            msg.header.frame_id,
            len(msg.sets),
            [len(s.vertices) for s in msg.sets],
            len(msg.waypoints),
        )
        if refused is not None:
            self._publish(refused)
            return
        if msg.status != FeasibleSetArray.STATUS_OK:
            self._publish(follower.on_plan([], [], msg.plan_id, reachable=False))
            return
        try:
            sets = [msg_to_polygon(s) for s in msg.sets]
        except HierplanError as exc:
            self._publish(follower.reject("feasible_sets", str(exc)))
            return
        self._publish(follower.on_plan(sets, [(p.x, p.y) for p in msg.waypoints], msg.plan_id))

    # -- the solver thread ---------------------------------------------------------------------

    def _wake(self, why: Trigger) -> None:
        with self._wake_cv:
            self._wakes.add(why)
            self._wake_cv.notify()

    def _solver_loop(self) -> None:
        """Build the follower, then on each wake-up let it decide, until the node closes."""
        while True:
            with self._wake_cv:
                while not self._wakes and not self._closing and not self._rebuild:
                    self._wake_cv.wait()
                if self._closing:
                    return
                wakes, self._wakes = self._wakes, set()
            try:
                if self._rebuild or self.follower is None:
                    self._apply_params()
                for trigger in (Trigger.POSE, Trigger.PERIOD):
                    if trigger in wakes and self.follower is not None:
                        self._publish(self.follower.tick(self._now(), trigger))
            except Exception as exc:
                self._fail(exc)
                return

    def _fail(self, exc: Exception) -> None:
        """An unexpected error in the solver thread: stop the wheels, report it, and raise it
        in the executor (the node then ends as from a failing callback)."""
        if not self.context.ok():
            return  # shut down under a solve (Ctrl-C): on_shutdown stops the wheels
        with contextlib.suppress(Exception):
            self._report(Status.SOLVER_FAILED, f"internal error: {exc!r}")
            self.publish_wheels(0.0, 0.0)
        self.get_logger().fatal(f"solver thread failed: {exc!r}")
        self._solver_error = exc
        self._error_gc.trigger()

    def _raise_solver_error(self) -> None:
        if self._solver_error is not None:
            raise self._solver_error

    def _close_solver(self) -> None:
        with self._wake_cv:
            self._closing = True
            self._wake_cv.notify()
        if self._solver.is_alive() and self._solver is not threading.current_thread():
            self._solver.join(timeout=10.0)

    # -- outputs -------------------------------------------------------------------------------

    def _report(self, code: Status, message: str) -> None:
        self.status.set(status_code(code), message)

    def _publish(self, out: FollowerOutput) -> None:
        """Publish what one follower decision produced: command, trajectory, request, status."""
        if out.command is not None:
            self._send(out.command)
        traj, rep = out.trajectory, out.report
        if traj is not None and rep is not None and out.solved:
            code = _SOLVER_STATUS.get(rep.state, BSplineTrajectory.SOLVER_OK)
            stamp = self.get_clock().now().to_msg()
            self._traj_pub.publish(
                trajectory_to_msg(traj, stamp, code, rep.iterations, rep.solve_ms * 1e-3)
            )
        if out.replan is not None:
            req = PlannerStatus()
            req.header.stamp = self.get_clock().now().to_msg()
            req.node = self.get_fully_qualified_name()
            req.code = PlannerStatus.SOLVER_FAILED
            req.message = out.replan.reason
            self._replan_pub.publish(req)
        self._report(out.status, out.message)

    def _on_command(self) -> None:
        follower = self.follower
        if follower is None:
            self.publish_wheels(0.0, 0.0)
            return
        self._send(follower.command(self._now()))
        self._report(*follower.status)

    def _send(self, cmd: WheelCommand) -> None:
        self.publish_wheels(cmd.left, cmd.right, cmd.tag if isinstance(cmd.tag, Time) else None)

    def publish_wheels(self, left: float, right: float, stamp: Time | None = None) -> None:
        """Publish one WheelSpeeds command (m/s), stamped with ``stamp`` (the pose its
        trajectory was solved from) or, when ``None``, with the node clock."""
        msg = WheelSpeeds()
        msg.header.stamp = stamp if stamp is not None else self.get_clock().now().to_msg()
        msg.header.frame_id = "base_link"
        msg.left, msg.right = float(left), float(right)
        self._last_wheels = (msg.left, msg.right)
        self._cmd_pub.publish(msg)

    def destroy_node(self) -> None:
        """Stop the solver thread, then destroy the node."""
        self._close_solver()
        super().destroy_node()

    def on_shutdown(self) -> None:
        """Stop the solver thread and leave the robot stopped."""
        self._close_solver()
        try:
            for _ in range(3):
                self.publish_wheels(0.0, 0.0)
                time.sleep(0.01)
        except Exception:  # the context may already be shutting down
            pass


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run hierplan_mid rhc_planner``."""
    # The executor's and the solver's threads share the GIL: hand it over within 1 ms.
    sys.setswitchinterval(0.001)
    run_node(RhcPlannerNode, args, threads=1)  # the solves have their own thread


if __name__ == "__main__":
    main()
