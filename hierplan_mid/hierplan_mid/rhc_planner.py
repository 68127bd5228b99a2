"""Node ``rhc_planner``: the receding-horizon B-spline planner (paper Sec. III.B.2-4).

Subscribes ``feasible_sets`` (hierplan_msgs/FeasibleSetArray, latched) and ``robot_pose``
(geometry_msgs/PoseStamped). Each new pose wakes the solver (``solve_on_pose``, default on): the
OCP is solved from that pose at once, or, when a solve is still running, from the newest pose
when it ends (poses in between are skipped, never queued). A timer every ``period`` seconds
solves when no pose-driven solve happened within the last period (and always when
``solve_on_pose`` is off, the paper's fixed-rate loop), and reports NO_POSE / STALE_INPUT /
NO_PLAN when there is nothing to solve from. Each solve publishes ``trajectory``
(hierplan_msgs/BSplineTrajectory with solver status, iterations and solve time) and, right
after it, a ``wheel_speeds`` command from the new trajectory; besides, at ``command_rate`` Hz
``wheel_speeds`` (hierplan_msgs/WheelSpeeds) is evaluated on the node clock (so
``use_sim_time`` works) from the current trajectory, always inside the wheel limits.

``WheelSpeeds.header.stamp`` is the stamp of the ``robot_pose`` (for the localiser: of the
camera image) the commanded trajectory was solved from, so image -> command latency can be
measured on the wire; a stop with no trajectory (no pose, stale pose, no plan) is stamped
with the node clock. Zero wheel speeds with a ``planner_status`` of NO_POSE / STALE_INPUT (no
pose within ``pose_timeout``) / NO_PLAN; SOLVER_FAILED while falling back or stopping;
GOAL_REACHED within ``goal_tolerance`` of the last waypoint.

Dead ends: when the wheels are stopped and every solve has failed for ``stuck_time`` (a
non-reversing robot stopped facing a set's edge a few cm ahead has no certifiable
trajectory, and nothing changes by itself), the node reports SOLVER_FAILED ``stuck: ...``,
publishes the same as a request on ``replan_request`` (hierplan_msgs/PlannerStatus, COMMAND;
the global_planner replans from where the robot stands) and, when there is room, pivots about
one stopped wheel inside the feasible set holding the robot (:func:`plan_pivot`,
:meth:`RhcPlannerNode._check_stuck`).

Threads: the solves run in the node's own solver thread (:meth:`RhcPlannerNode._solver_loop`),
woken by each new pose and by the ``period`` timer; the subscriptions and the 50 Hz command
timer run on a single-threaded executor beside it. So a solve never starves the pose
subscription or the commands (CasADi releases the GIL while it solves), two solves never
overlap, and a pose reaches the solver without a second executor dispatch. (rclpy's
MultiThreadedExecutor, with a callback group per role, did the same at a higher CPU cost in its
spin loop.) An unexpected error in the solver thread stops the wheels and is raised in the
executor, so the process fails as it would from a callback.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.node import Node

from hierplan.errors import HierplanError
from hierplan.geometry import ConvexPolygon
from hierplan.ros.convert import msg_to_polygon, pose_to_xytheta, stamp_to_seconds
from hierplan.ros.node import StatusPublisher, run_node
from hierplan.ros.qos import COMMAND, LATCHED, POSE, TRAJECTORY
from hierplan.trajectory import (
    PlannerState,
    RecedingHorizonPlanner,
    RHCConfig,
    SplineTrajectory,
    clamp_wheels,
    wheel_speeds,
)
from hierplan.trajectory.ocp import QP_SOLVERS, SOLVERS, OCPConfig
from hierplan.world import Robot
from hierplan_msgs.msg import BSplineTrajectory, FeasibleSetArray, PlannerStatus, WheelSpeeds

_RANGES: dict[str, tuple[float, float, float, str]] = {
    # name: (default, min, max, description)
    "horizon": (4.0, 0.5, 20.0, "OCP horizon T, s (paper: 4 known map, 5 unknown)"),
    "period": (0.1, 0.02, 2.0, "re-planning period dT, s"),
    "min_solve_interval": (
        0.05,
        0.0,
        2.0,
        "solve_on_pose: a pose arriving sooner than this after the last solve began is "
        "skipped, not solved from later, s",
    ),
    "command_rate": (50.0, 1.0, 200.0, "wheel command rate, Hz"),
    "max_wheel_speed": (0.1524, 0.01, 2.0, "maximum wheel rim speed, m/s"),
    "min_wheel_speed": (0.0, 0.0, 2.0, "minimum wheel rim speed, m/s (0: no reversing)"),
    "wheel_separation": (0.1397, 0.01, 2.0, "distance between the wheels, m"),
    "robot_radius": (0.09, 0.0, 2.0, "robot radius, m (the sets are for the robot centre)"),
    "goal_tolerance": (0.05, 0.005, 1.0, "goal reached within this distance, m"),
    "pose_timeout": (0.5, 0.02, 30.0, "stop when no pose arrived for this long, s"),
    "waypoint_tolerance": (
        0.0,
        0.0,
        1.0,
        "drop waypoints within this distance of the line through their neighbours (a grid "
        "path's cell centres along a straight run), m; 0 keeps them all",
    ),
    "stuck_time": (
        1.5,
        0.0,
        30.0,
        "stopped with every solve failing for this long: recover (pivot inside the current set, "
        "ask global_planner to replan), s; 0 never",
    ),
    "pivot_speed": (
        0.06,
        0.005,
        2.0,
        "rim speed of the moving wheel in a recovery pivot (capped at max_wheel_speed), m/s",
    ),
    "waypoint_lookahead": (
        0.0,
        0.0,
        5.0,
        "the first target is the first waypoint at least this far along the path from the "
        "plan's start (or the last one), m; 0 keeps the next waypoint",
    ),
}


def condition_waypoints(
    waypoints: list[tuple[float, float]], tolerance: float, lookahead: float
) -> list[tuple[float, float]]:
    """The waypoints the OCP aims at, from a global plan's (start first, goal last).

    The OCP's cost pulls the end of each plan towards the current waypoint, so a waypoint a
    few centimetres ahead makes the robot crawl at the minimum speed: the best plan then
    barely moves. A grid planner's path has one waypoint per cell and every replan (one per
    cell the robot enters) starts again at the next one. So: waypoints closer than
    ``tolerance`` to the line through their neighbours are dropped (Douglas-Peucker, ends
    kept), then every waypoint after the start that lies less than ``lookahead`` along the
    path from it, except the last. Safety does not depend on waypoints: the feasible sets
    constrain every plan, and a target beyond the current set is pulled into its overlap
    with the next one.
    """
    pts = [(float(x), float(y)) for x, y in waypoints]
    if len(pts) > 2 and tolerance > 0.0:
        pts = _douglas_peucker(pts, tolerance)
    if len(pts) > 2 and lookahead > 0.0:
        run, keep = 0.0, 1
        for i in range(1, len(pts) - 1):
            run += math.dist(pts[i - 1], pts[i])
            if run >= lookahead:
                break
            keep = i + 1
        pts = [pts[0], *pts[keep:]]
    return pts


def _douglas_peucker(pts: list[tuple[float, float]], tol: float) -> list[tuple[float, float]]:
    """Ramer-Douglas-Peucker simplification of a polyline (first and last points kept)."""
    (ax, ay), (bx, by) = pts[0], pts[-1]
    dx, dy = bx - ax, by - ay
    norm = math.hypot(dx, dy)
    best, index = -1.0, 0
    for i in range(1, len(pts) - 1):
        px, py = pts[i]
        if norm > 0.0:
            d = abs(dy * (px - ax) - dx * (py - ay)) / norm
        else:
            d = math.hypot(px - ax, py - ay)
        if d > best:
            best, index = d, i
    if best <= tol:
        return [pts[0], pts[-1]]
    left = _douglas_peucker(pts[: index + 1], tol)
    return left[:-1] + _douglas_peucker(pts[index:], tol)


@dataclass(frozen=True)
class Pivot:
    """A recovery pivot about one stopped wheel (see :func:`plan_pivot`).

    ``direction`` is +1 (counter-clockwise: the left wheel stands, the right one drives) or -1
    (clockwise: the right wheel stands); ``angle`` is the heading change to make, rad (> 0);
    ``checked`` the heading change up to which the swept centre was checked inside ``set_index``.
    """

    direction: int
    angle: float
    checked: float
    set_index: int

    def wheels(self, speed: float) -> tuple[float, float]:
        """(left, right) rim speeds of this pivot with the moving wheel at ``speed``."""
        return (0.0, speed) if self.direction > 0 else (speed, 0.0)


def pivot_centre(
    pose: tuple[float, float, float], wheel_separation: float, direction: int, angle: float
) -> tuple[float, float]:
    """The robot centre after pivoting by ``angle`` (rad, >= 0) about the stopped wheel on the
    ``direction`` side (+1: left wheel, turning counter-clockwise; -1: right, clockwise)."""
    x, y, th = pose
    h = 0.5 * wheel_separation
    # The stopped wheel sits h to the left (direction +1) or right (-1) of the centre; the
    # centre circles it at radius h, starting along the heading.
    wx, wy = x - direction * h * math.sin(th), y + direction * h * math.cos(th)
    a = direction * angle
    c, s = math.cos(a), math.sin(a)
    rx, ry = x - wx, y - wy
    return wx + c * rx - s * ry, wy + s * rx + c * ry


def plan_pivot(
    pose: tuple[float, float, float],
    sets: list[ConvexPolygon],
    wheel_separation: float,
    desired_heading: float,
    margin: float,
    overshoot: float = math.radians(10.0),
    min_angle: float = math.radians(10.0),
    max_angle: float = math.radians(120.0),
    step: float = math.radians(1.0),
) -> Pivot | None:
    """A pivot about one stopped wheel that stays inside the feasible set holding the robot.

    Why: the robot cannot reverse (wheel speeds >= 0), and its tightest turn is a pivot about
    one stopped wheel, the centre on a circle of radius L/2 starting along the heading. Stopped
    a few centimetres in front of a set's edge, no trajectory the OCP can certify leaves that
    spot (every one would need to turn on the spot), so every solve fails for ever. A pivot is
    the one motion that turns it within the wheel limits (0 and a forward speed). Each feasible
    set is convex and lies in the free configuration space (the obstacles grown by the robot
    radius), so a centre that stays inside a set, ``margin`` from its edges, keeps the disc off
    the obstacles: the swept centre is sampled every ``step`` (the chord of a 1-degree step on
    a 7 cm circle leaves it by 0.01 mm) up to the turn plus ``overshoot`` (pose latency).

    The side is the one turning towards ``desired_heading`` (the next waypoint) when that side
    has room for at least ``min_angle``; else the other side. The turn is the heading error
    towards ``desired_heading`` (at least ``min_angle``, at most ``max_angle``), cut to the
    room checked. ``None`` when neither side has room (then only a new plan can help).
    """
    x, y, th = pose
    p = (x, y)
    holding = [k for k, s in enumerate(sets) if s.margin(p) >= 0.0]
    if not holding:
        return None
    k = max(holding, key=lambda i: sets[i].margin(p))
    poly = sets[k]
    err = math.atan2(math.sin(desired_heading - th), math.cos(desired_heading - th))
    best: Pivot | None = None
    preferred = 1 if err >= 0 else -1
    for direction in (preferred, -preferred):
        room = 0.0
        a = step
        while a <= max_angle + overshoot + 1e-12:
            if poly.margin(pivot_centre(pose, wheel_separation, direction, a)) < margin:
                break
            room = a
            a += step
        usable = room - overshoot
        if usable < min_angle:
            continue
        want = abs(err) if direction == preferred else math.pi / 4.0
        angle = min(max(want, min_angle), max_angle, usable)
        best = Pivot(direction=direction, angle=angle, checked=room, set_index=k)
        break
    return best


#: Least distance (m) the centre keeps from the set's edge during a recovery pivot, on the
#: plan and as measured (localisation noise is about a millimetre; the sets already carry the
#: safety margin on the robot radius).
_PIVOT_MARGIN = 0.005

_STRUCTURAL = {
    "horizon",
    "max_wheel_speed",
    "min_wheel_speed",
    "wheel_separation",
    "solver",
    "qp_solver",
    "sqp_max_iter",
}


class RhcPlannerNode(Node):
    """The rhc_planner node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("rhc_planner")
        for name, (default, lo, hi, text) in _RANGES.items():
            self.declare_parameter(
                name,
                default,
                ParameterDescriptor(
                    description=text,
                    type=ParameterType.PARAMETER_DOUBLE,
                    floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)],
                ),
            )
        self.declare_parameter(
            "solve_on_pose",
            True,
            ParameterDescriptor(
                description=(
                    "solve as soon as a new robot_pose arrives (off: only every period, the "
                    "paper's fixed-rate loop)"
                ),
                type=ParameterType.PARAMETER_BOOL,
            ),
        )
        for name, default, text in (
            ("solver", OCPConfig().solver, f"NLP solver of the warm steps: {', '.join(SOLVERS)}"),
            ("qp_solver", OCPConfig().qp_solver, f"QP solver of the SQP: {', '.join(QP_SOLVERS)}"),
        ):
            self.declare_parameter(
                name,
                default,
                ParameterDescriptor(description=text, type=ParameterType.PARAMETER_STRING),
            )
        self.declare_parameter(
            "sqp_max_iter",
            OCPConfig().sqp_max_iter,
            ParameterDescriptor(
                description=(
                    "SQP iteration limit per solve: a plan that stops at it is followed when it "
                    "passes the certificate, else IPOPT takes over (bounds the slow steps)"
                ),
                type=ParameterType.PARAMETER_INTEGER,
                integer_range=[IntegerRange(from_value=1, to_value=100, step=1)],
            ),
        )
        self.add_on_set_parameters_callback(self._on_params)
        self._lock = threading.Lock()
        self._pose: tuple[float, float, float] | None = None
        self._pose_time: float | None = None
        self._pose_stamp = 0.0
        self._pose_stamp_msg = Time()
        # Poses are numbered as they arrive; a pose-driven solve only runs for a newer one.
        self._pose_seq = 0
        self._solved_seq = 0
        self._last_solve: float | None = None  # node-clock time the last solve began
        # Stamp of the pose the followed trajectory was solved from (WheelSpeeds' stamp).
        self._traj_stamp: Time | None = None
        # The end-of-trajectory stop (see _end_guard): (trajectory, start time, local time).
        self._end_stop: tuple[SplineTrajectory, float, float] | None = None
        self._plan_id: int | None = None
        self._plan: tuple[list[Any], list[tuple[float, float]]] | None = None
        self._new_plan = False
        self._rebuild = True
        self._planner: RecedingHorizonPlanner | None = None
        self.status = StatusPublisher(self)
        self.create_subscription(FeasibleSetArray, "feasible_sets", self._on_sets, LATCHED)
        self.create_subscription(PoseStamped, "robot_pose", self._on_pose, POSE)
        self._traj_pub = self.create_publisher(BSplineTrajectory, "trajectory", TRAJECTORY)
        self._cmd_pub = self.create_publisher(WheelSpeeds, "wheel_speeds", COMMAND)
        # The solver thread (see _solver_loop) waits for a wake-up: a new pose ("pose") or the
        # period timer's tick ("tick"); a pose arriving during a solve is taken (the newest
        # one) as soon as the running solve ends.
        self._wake_cv = threading.Condition()
        self._wakes: set[str] = set()
        self._closing = False
        self._solve_timer = self.create_timer(self._p("period"), self._on_period)
        self._cmd_timer = self.create_timer(1.0 / self._p("command_rate"), self._on_command)
        # An unexpected error in the solver thread is raised again in the executor by this.
        self._solver_error: BaseException | None = None
        self._error_gc = self.create_guard_condition(self._raise_solver_error)
        # Recovery (see _check_stuck): since when every solve failed with the wheels stopped,
        # and the pivot in progress: (pivot, start pose, start time, speed, time limit).
        self._last_wheels = (0.0, 0.0)
        self._stuck_since: float | None = None
        self._recovery: tuple[Pivot, tuple[float, float, float], float, float, float] | None = None
        self._replan_pub = self.create_publisher(PlannerStatus, "replan_request", COMMAND)
        self._halted_reason: tuple[int, str] | None = (PlannerStatus.NO_PLAN, "no plan yet")
        self.status.set(PlannerStatus.NO_PLAN, "waiting for feasible_sets")
        self._solver = threading.Thread(target=self._solver_loop, name="rhc_solver", daemon=True)
        self._solver.start()

    # -- parameters ----------------------------------------------------------------------------

    def _p(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _on_params(self, params: list[Any]) -> SetParametersResult:
        new = {p.name: p.value for p in params}
        cur = {n: self._p(n) for n in (*_RANGES, "solver", "qp_solver")}
        cur.update(new)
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
        if set(new) & (_STRUCTURAL | {"period", "goal_tolerance", "robot_radius"}):
            self._rebuild = True
        return SetParametersResult(successful=True)

    def _make_planner(self) -> RecedingHorizonPlanner:
        robot = Robot(
            radius=self._p("robot_radius"),
            wheel_separation=self._p("wheel_separation"),
            max_wheel_speed=self._p("max_wheel_speed"),
            min_wheel_speed=self._p("min_wheel_speed"),
        )
        cfg = RHCConfig(
            period=self._p("period"),
            goal_tolerance=self._p("goal_tolerance"),
            ocp=OCPConfig(
                horizon=self._p("horizon"),
                solver=self._p("solver"),
                qp_solver=self._p("qp_solver"),
                sqp_max_iter=self._p("sqp_max_iter"),
            ),
        )
        planner = RecedingHorizonPlanner(robot, cfg)
        # Building every solver structure takes ~2 s of CPU (much longer in wall time on a
        # loaded machine): say so, rather than leave an older status standing meanwhile.
        self.status.set(PlannerStatus.NO_PLAN, "building the solvers (warm-up)")
        t0 = time.monotonic()
        planner.ocp.warm_up()
        self.get_logger().info(f"solvers built in {time.monotonic() - t0:.1f} s")
        return planner

    # -- inputs --------------------------------------------------------------------------------

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_pose(self, msg: PoseStamped) -> None:
        xyt = pose_to_xytheta(msg)
        if not all(math.isfinite(v) for v in xyt):
            self.status.set(PlannerStatus.INVALID_INPUT, "robot_pose has a NaN or infinite entry")
            return
        stamp = stamp_to_seconds(msg.header.stamp)
        with self._lock:
            self._pose = xyt
            self._pose_time = self._now()
            self._pose_stamp = stamp
            self._pose_stamp_msg = msg.header.stamp
            self._pose_seq += 1
        if self._p("solve_on_pose"):
            self._wake("pose")

    def _on_sets(self, msg: FeasibleSetArray) -> None:
        if msg.status != FeasibleSetArray.STATUS_OK or not msg.sets:
            with self._lock:
                self._plan, self._plan_id = None, msg.plan_id
            self.status.set(PlannerStatus.NO_PLAN, f"global plan status {msg.status}: no sets")
            return
        try:
            sets = [msg_to_polygon(s) for s in msg.sets]
        except HierplanError as exc:
            self.status.set(PlannerStatus.INVALID_INPUT, f"feasible_sets: {exc}")
            return
        wps = [(p.x, p.y) for p in msg.waypoints]
        if len(wps) < 2 or not all(math.isfinite(c) for p in wps for c in p):
            self.status.set(
                PlannerStatus.INVALID_INPUT, "feasible_sets: need >= 2 finite waypoints"
            )
            return
        wps = condition_waypoints(wps, self._p("waypoint_tolerance"), self._p("waypoint_lookahead"))
        with self._lock:
            self._plan = (sets, wps)
            self._plan_id = msg.plan_id
            self._new_plan = True

    # -- the solve (on each new pose, else every period) -------------------------------------

    def _halt(self, code: int, message: str) -> None:
        if self._planner is not None:
            self._planner.halt()
        self._halted_reason = (code, message)
        self.status.set(code, message)

    def _wake(self, why: str) -> None:
        with self._wake_cv:
            self._wakes.add(why)
            self._wake_cv.notify()

    def _on_period(self) -> None:
        self._wake("tick")

    def _solver_loop(self) -> None:
        """The solver thread: on each wake-up, the pose-driven solve (:meth:`_on_wake`) and/or
        the period's checks (:meth:`_on_solve_timer`), one at a time, until the node closes."""
        while True:
            with self._wake_cv:
                while not self._wakes and not self._closing:
                    self._wake_cv.wait()
                if self._closing:
                    return
                wakes, self._wakes = self._wakes, set()
            try:
                if "pose" in wakes:
                    self._on_wake()
                if "tick" in wakes:
                    self._on_solve_timer()
            except Exception as exc:
                self._fail(exc)
                return

    def _fail(self, exc: Exception) -> None:
        """An unexpected error in the solver thread: stop the wheels, report it, and raise it
        in the executor (the node then ends as from a failing callback)."""
        self.get_logger().fatal(f"solver thread failed: {exc!r}")
        try:
            self._halt(PlannerStatus.SOLVER_FAILED, f"internal error: {exc!r}")
            self.publish_wheels(0.0, 0.0)
        finally:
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

    def _on_wake(self) -> None:
        """A new pose arrived: solve from the newest one, unless it was solved already or the
        last solve began less than ``min_solve_interval`` ago. A skipped pose is not solved
        from later (the next pose wakes the solver again), so every solve starts from a pose
        that has just arrived instead of one that waited for the solver; and the solve rate,
        hence the CPU the planner takes from the camera and the localiser, stays bounded."""
        with self._lock:
            fresh = self._pose_seq > self._solved_seq
        last = self._last_solve
        if not fresh:
            return
        if last is not None and self._now() - last < self._p("min_solve_interval"):
            return
        self._solve()

    def _on_solve_timer(self) -> None:
        """Every period: the fixed-rate loop when ``solve_on_pose`` is off. Otherwise a solve
        only for a pose no solve has taken yet and when none began within the last period,
        and without a new pose the input checks alone, so NO_PLAN / NO_POSE / STALE_INPUT are
        reported (and the wheels stopped) when no pose arrives."""
        if not self._p("solve_on_pose") or self._rebuild or self._planner is None:
            self._solve()
            return
        now = self._now()
        with self._lock:
            fresh = self._pose_seq > self._solved_seq
            pose_time, no_plan = self._pose_time, self._plan is None
        if fresh:
            if self._last_solve is None or now - self._last_solve >= self._p("period"):
                self._solve()
        elif no_plan:
            self._halt(PlannerStatus.NO_PLAN, "no feasible sets received")
        elif pose_time is None:
            self._halt(PlannerStatus.NO_POSE, "no robot_pose received yet")
        elif now - pose_time > self._p("pose_timeout"):
            self._halt(PlannerStatus.STALE_INPUT, f"robot_pose is {now - pose_time:.2f} s old")

    def _solve(self) -> None:
        now = self._now()
        self._last_solve = now
        if self._recovery is not None:
            # A pivot is running (the command timer drives and ends it): no solve from a
            # turning robot; the next solve starts from rest where the pivot ended.
            with self._lock:
                self._solved_seq = self._pose_seq
            return
        with self._lock:
            pose, pose_time, plan = self._pose, self._pose_time, self._plan
            stamp, stamp_msg = self._pose_stamp, self._pose_stamp_msg
            self._solved_seq = self._pose_seq
            new_plan, self._new_plan = self._new_plan, False
            rebuild, self._rebuild = self._rebuild, False
        if rebuild or self._planner is None:
            try:
                self._planner = self._make_planner()
            except HierplanError as exc:
                self._halt(PlannerStatus.INVALID_INPUT, f"parameters: {exc}")
                return
            if abs(self._solve_timer.timer_period_ns * 1e-9 - self._p("period")) > 1e-9:
                self._solve_timer.cancel()
                self._solve_timer = self.create_timer(self._p("period"), self._on_period)
            new_plan = plan is not None
        planner = self._planner
        if plan is None:
            self._halt(PlannerStatus.NO_PLAN, "no feasible sets received")
            return
        if new_plan:
            try:
                planner.set_plan(plan[0], plan[1])
            except HierplanError as exc:
                self._halt(PlannerStatus.INVALID_INPUT, f"feasible_sets: {exc}")
                return
        if pose is None or pose_time is None:
            self._halt(PlannerStatus.NO_POSE, "no robot_pose received yet")
            return
        age = now - pose_time
        if age > self._p("pose_timeout"):
            self._halt(PlannerStatus.STALE_INPUT, f"robot_pose is {age:.2f} s old")
            return
        if now - stamp > self._p("pose_timeout"):
            # Received recently but measured long ago (a lagging camera or localiser, or a
            # lagging /clock with use_sim_time): planning from it "now" would start the plan
            # where the robot was, not where it is (seen: 0.4 m behind at time scale 2 on a
            # loaded machine, and the robot drove into an obstacle). It is a stale pose.
            self._halt(
                PlannerStatus.STALE_INPUT, f"robot_pose was measured {now - stamp:.2f} s ago"
            )
            return
        self._halted_reason = None
        # The plan starts at the pose's own stamp (unless that is in the future: other
        # clocks): commands are evaluated at "now", so the camera and transport latency
        # between the measurement and this solve is accounted for.
        t_plan = stamp if stamp <= now else now
        before = planner.trajectory
        try:
            rep = planner.step(t_plan, pose)
        except HierplanError as exc:
            self._halt(PlannerStatus.INVALID_INPUT, str(exc))
            return
        traj = planner.trajectory
        if traj is not None and traj is not before:
            # A new trajectory, solved from this pose: command from it at once (stamped with
            # the pose's stamp) instead of waiting for the next command tick.
            self._traj_stamp = stamp_msg
            self._on_command()
        if rep.state in (PlannerState.FALLBACK, PlannerState.STOPPING):
            if self._check_stuck(now, pose, planner, rep.message):
                return
        else:
            self._stuck_since = None
        if rep.state is PlannerState.GOAL_REACHED:
            self.status.set(PlannerStatus.GOAL_REACHED, rep.message)
        elif rep.state in (PlannerState.FALLBACK, PlannerState.STOPPING):
            self.status.set(PlannerStatus.SOLVER_FAILED, rep.message)
        elif rep.state is PlannerState.NO_PLAN:
            self.status.set(PlannerStatus.NO_PLAN, rep.message)
        else:
            self.status.set(PlannerStatus.OK, "following the plan")
        if traj is None or rep.solve_ms == 0.0:
            return  # nothing was solved this period (e.g. goal reached)
        out = BSplineTrajectory()
        out.header.stamp = self.get_clock().now().to_msg()
        out.header.frame_id = "map"
        sec = math.floor(traj.start_time)
        out.start_time = Time(sec=int(sec), nanosec=round((traj.start_time - sec) * 1e9) % 10**9)
        out.degree = traj.basis.degree
        out.knots = [float(k) for k in traj.basis.knots]
        out.control_points = [Point(x=float(x), y=float(y), z=0.0) for x, y in traj.control_points]
        out.horizon = float(traj.basis.horizon)
        out.solver_status = {
            PlannerState.OK: BSplineTrajectory.SOLVER_OK,
            PlannerState.FALLBACK: BSplineTrajectory.SOLVER_FALLBACK,
            PlannerState.STOPPING: BSplineTrajectory.SOLVER_STOPPING,
        }.get(rep.state, BSplineTrajectory.SOLVER_OK)
        out.iterations = max(0, rep.iterations)
        out.solve_time = rep.solve_ms * 1e-3
        self._traj_pub.publish(out)

    # -- recovery from a dead end (every solve failing while stopped) -------------------------

    def _check_stuck(
        self,
        now: float,
        pose: tuple[float, float, float],
        planner: RecedingHorizonPlanner,
        why: str,
    ) -> bool:
        """After a failed solve: recover when the wheels have been stopped and every solve has
        failed for ``stuck_time``. True when a recovery began (the caller reports nothing more).

        Why: a non-reversing robot stopped just in front of a feasible set's edge (after any
        stop next to a passage wall) has no certifiable trajectory, so without a change every
        later solve fails the same way, and the global planner, which replans when the robot
        changes cells or leaves the corridor, sees no reason to replan. So this node (1) says
        so on ``planner_status`` (SOLVER_FAILED, with the reason and what it does about it),
        (2) asks the global planner for a new plan on ``replan_request`` (the plan then starts
        where the robot stands), and (3) turns the robot on the spot where it can: a pivot
        about one stopped wheel (wheels 0 and ``pivot_speed``, inside the limits) checked to
        keep the centre inside the feasible set holding it (:func:`plan_pivot`), so the
        recovery never leaves the certified sets. The next solve starts from rest, facing
        into the set; should it fail again, the same happens ``stuck_time`` later.
        """
        limit = float(self._p("stuck_time"))
        if limit <= 0.0 or self._last_wheels != (0.0, 0.0):
            self._stuck_since = None
            return False
        if self._stuck_since is None:
            self._stuck_since = now
            return False
        if now - self._stuck_since < limit:
            return False
        self._stuck_since = None
        robot = planner.robot
        x, y, th = pose
        wp = planner.waypoints[min(planner.waypoint_index, len(planner.waypoints) - 1)]
        heading = math.atan2(float(wp[1]) - y, float(wp[0]) - x)
        pivot = None
        if robot.min_wheel_speed <= 0.0:
            pivot = plan_pivot(
                pose, planner.sets, robot.wheel_separation, heading, margin=_PIVOT_MARGIN
            )
        where = f"stopped at ({x:.3f}, {y:.3f}) heading {math.degrees(th):.0f} deg"
        if pivot is None:
            action = "no room to pivot inside the set holding the robot"
        else:
            side = "counter-clockwise about the left" if pivot.direction > 0 else (
                "clockwise about the right"
            )  # fmt: skip
            action = f"pivoting {math.degrees(pivot.angle):.0f} deg {side} wheel"
        reason = f"stuck: {why} for {limit:.1f} s, {where}; {action}; asked for a new plan"
        request = PlannerStatus()
        request.header.stamp = self.get_clock().now().to_msg()
        request.node = self.get_fully_qualified_name()
        request.code = PlannerStatus.SOLVER_FAILED
        request.message = reason
        self._replan_pub.publish(request)
        self.status.set(PlannerStatus.SOLVER_FAILED, reason)
        if pivot is None:
            return True
        speed = min(float(self._p("pivot_speed")), robot.max_wheel_speed)
        # The heading turns at speed / L; allow twice the nominal time (wheel dynamics).
        duration = 2.0 * pivot.angle * robot.wheel_separation / speed + 0.5
        planner.halt()
        self._recovery = (pivot, pose, now, speed, duration)
        return True

    def _recovery_command(self, now: float) -> tuple[float, float] | None:
        """The wheels of the pivot in progress, or ``None`` when it ended (then the next solve
        starts from rest). It ends when the measured heading turned by the planned angle, when
        the measured centre comes within the safety margin of the set's edge, at its time limit
        or on a stale pose -- always with the wheels stopped."""
        rec = self._recovery
        if rec is None:
            return None
        pivot, start, t0, speed, duration = rec
        with self._lock:
            pose, pose_time = self._pose, self._pose_time
        planner = self._planner
        stale = pose_time is None or now - pose_time > self._p("pose_timeout")
        end = ""
        if pose is None or stale or planner is None:
            end = "no fresh pose"
        else:
            turned = pivot.direction * math.atan2(
                math.sin(pose[2] - start[2]), math.cos(pose[2] - start[2])
            )
            inside = (
                planner.sets[pivot.set_index].margin(pose[:2])
                if pivot.set_index < len(planner.sets)
                else -1.0
            )
            if turned >= pivot.angle:
                end = f"turned {math.degrees(turned):.0f} deg"
            elif inside < _PIVOT_MARGIN:
                end = f"centre {inside:.3f} m from the set's edge"
            elif now - t0 > duration:
                end = f"time limit, turned {math.degrees(turned):.0f} deg"
        if not end:
            return pivot.wheels(speed)
        self._recovery = None
        self._stuck_since = None
        if planner is not None:
            planner.halt()
        self.status.set(
            PlannerStatus.SOLVER_FAILED, f"recovery pivot ended: {end}; solving from rest"
        )
        return None

    # -- wheel commands (command_rate Hz) ------------------------------------------------------

    def _on_command(self) -> None:
        now = self._now()
        ul, ur = 0.0, 0.0
        stamp: Time | None = None
        if self._recovery is not None:
            wheels = self._recovery_command(now)
            if wheels is not None:
                self.publish_wheels(*wheels)
                return
        planner = self._planner
        with self._lock:
            pose_time = self._pose_time
        stale = pose_time is None or now - pose_time > self._p("pose_timeout")
        if planner is not None and self._halted_reason is None and not stale:
            # Read the stamp before the command: a solve replacing the trajectory in between
            # then at worst stamps the new command with the older pose (never a newer one).
            stamp = self._traj_stamp
            if planner.trajectory is None:
                stamp = None
            ul, ur = self._end_guard(planner, now)
        elif stale and pose_time is not None and planner is not None:
            # Between solves: stop at once, the next solve reports STALE_INPUT.
            planner.halt()
        self.publish_wheels(ul, ur, stamp)

    def _end_guard(self, planner: RecedingHorizonPlanner, now: float) -> tuple[float, float]:
        """The planner's command at ``now``, but never past the end of the followed trajectory.

        Past its end the planner keeps the end's wheel speeds (its local time is clamped to
        the horizon), so a robot whose solves keep failing, or take longer than the rest of
        the trajectory (a loaded machine: seconds), would drive on, out of its feasible sets.
        When no newer trajectory replaced the followed one and at most half a stop time is
        left of it, this begins a controlled stop of its own along the same path: both wheel
        speeds fall linearly to 0 over ``stop_time`` while the local time advances by the
        distance actually covered, so the robot stops on the certified curve, at its end at
        the latest. A new trajectory ends it.
        """
        traj = planner.trajectory
        if traj is None or planner.stopping:
            self._end_stop = None
            return planner.command(now)
        stop = self._end_stop
        if stop is not None and stop[0] is not traj:
            stop = self._end_stop = None
        ts = planner.config.stop_time
        horizon = traj.basis.horizon
        if stop is None:
            if traj.end_time - now > 0.5 * ts + 1.0 / self._p("command_rate"):
                return planner.command(now)
            tau0 = min(max(now - traj.start_time, 0.0), horizon)
            stop = self._end_stop = (traj, now, tau0)
            self.status.set(
                PlannerStatus.SOLVER_FAILED,
                "no new trajectory before the end of the followed one: controlled stop",
            )
        _, t0, tau0 = stop
        e = max(0.0, now - t0)
        if e >= ts:
            return 0.0, 0.0
        tau = min(tau0 + e - 0.5 * e * e / ts, horizon)
        ul, ur = wheel_speeds(
            traj.local(tau, 1), traj.local(tau, 2), planner.robot.wheel_separation
        )
        scale = 1.0 - e / ts
        ul_s, ur_s = scale * float(ul), scale * float(ur)
        robot = planner.robot
        if robot.min_wheel_speed > 0 and min(ul_s, ur_s) < robot.min_wheel_speed:
            return 0.0, 0.0  # cannot creep below the minimum: stop the motors
        return clamp_wheels(ul_s, ur_s, robot)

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
    # Two Python threads share the GIL here (the executor's and the solver's): hand it over
    # within 1 ms, not CPython's default 5 ms, so a pose or a command tick does not wait out
    # the other thread's slice.
    sys.setswitchinterval(0.001)
    run_node(RhcPlannerNode, args, threads=1)  # the solves have their own thread


if __name__ == "__main__":
    main()
