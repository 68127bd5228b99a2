"""rhc_planner over real DDS: a plan and poses in, bounded wheel commands and trajectories out;
a stale pose stops the wheels with STALE_INPUT; a plan with no sets means NO_PLAN."""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from typing import Any

import pytest

from hierplan.ros.convert import polygon_to_msg, pose_stamped, xy_points
from hierplan.ros.qos import COMMAND, LATCHED, POSE, STATUS, TRAJECTORY
from test.core.trajectory.worlds import L_SETS, L_WAYPOINTS
from test.harness import Graph, Probe

pytestmark = pytest.mark.ros

MAX = 0.1524


def _plan_msg(probe: Probe, status: int = 0) -> Any:
    from hierplan_msgs.msg import FeasibleSetArray

    msg = FeasibleSetArray()
    msg.header.stamp = probe.node.get_clock().now().to_msg()
    msg.header.frame_id = "map"
    msg.plan_id = 1
    msg.planner = "test/l-corridor"
    if status == 0:
        msg.sets = [polygon_to_msg(s, i) for i, s in enumerate(L_SETS)]
        msg.waypoints = xy_points(L_WAYPOINTS)
    msg.status = status
    return msg


_RECEIPT_AGE = re.compile(r"robot_pose is ([0-9.]+) s old")


def _start(graph: Graph, probe: Probe, **params: Any) -> None:
    graph.start_node(
        "rhc_planner", "hierplan_mid", "rhc_planner", params={"pose_timeout": 0.5, **params}
    )
    probe.wait_for_publisher("/wheel_speeds", timeout=30.0)


def test_plans_and_commands_within_the_wheel_limits_then_stops_on_a_stale_pose(
    graph: Graph, probe: Probe
) -> None:
    from geometry_msgs.msg import PoseStamped

    from hierplan_msgs.msg import BSplineTrajectory, FeasibleSetArray, PlannerStatus, WheelSpeeds

    _start(graph, probe)
    sets_pub = probe.node.create_publisher(FeasibleSetArray, "feasible_sets", LATCHED)
    pose_pub = probe.node.create_publisher(PoseStamped, "robot_pose", POSE)
    wheels = probe.subscribe("wheel_speeds", WheelSpeeds, COMMAND)
    trajs = probe.subscribe("trajectory", BSplineTrajectory, TRAJECTORY)
    status = probe.subscribe("planner_status", PlannerStatus, STATUS)
    sets_pub.publish(_plan_msg(probe))
    feeding = {"on": True}

    def feed() -> None:
        if feeding["on"]:
            stamp = probe.node.get_clock().now().to_msg()
            pose_pub.publish(pose_stamped(0.3, 0.3, math.pi, stamp))  # facing away from the goal

    probe.node.create_timer(0.05, feed)
    probe.spin_until(lambda: len(trajs) >= 3, 60.0, "3 trajectories")
    probe.spin_until(lambda: any(w.left > 0 or w.right > 0 for w in wheels), 10.0, "motion")
    t = trajs[-1]
    assert t.solver_status == BSplineTrajectory.SOLVER_OK
    assert t.degree == 3
    assert len(t.control_points) == len(t.knots) - t.degree - 1
    assert t.solve_time > 0.0
    assert math.hypot(t.control_points[0].x - 0.3, t.control_points[0].y - 0.3) < 1e-3
    n_before = len(wheels)
    probe.spin_until(lambda: len(wheels) >= n_before + 25, 10.0, "50 Hz commands")
    for w in wheels:
        assert 0.0 <= w.left <= MAX + 1e-12
        assert 0.0 <= w.right <= MAX + 1e-12
    assert any(s.code == PlannerStatus.OK for s in status)

    # Stop feeding poses: after pose_timeout the wheels must be zero and the status STALE_INPUT
    # for a pose *received* pose_timeout ago. (On a loaded machine a pose can also be processed
    # after it was measured more than pose_timeout ago -- also STALE_INPUT, "was measured ...
    # ago" -- before or just after the feed stops; that one does not prove the receipt timeout.)
    feeding["on"] = False
    n0 = len(status)

    def receipt_ages() -> list[float]:
        found = (
            _RECEIPT_AGE.fullmatch(s.message)
            for s in status[n0:]
            if s.code == PlannerStatus.STALE_INPUT
        )
        return [float(m.group(1)) for m in found if m is not None]

    probe.spin_until(lambda: bool(receipt_ages()), 10.0, "STALE_INPUT for the last pose's receipt")
    assert receipt_ages()[0] >= 0.5
    k = len(wheels)
    probe.spin_until(lambda: len(wheels) >= k + 10, 5.0, "commands after the stale pose")
    assert all(w.left == 0.0 and w.right == 0.0 for w in wheels[k:])


def test_no_plan_means_zero_wheels_and_no_plan_status(graph: Graph, probe: Probe) -> None:
    from geometry_msgs.msg import PoseStamped

    from hierplan_msgs.msg import FeasibleSetArray, PlannerStatus, WheelSpeeds

    _start(graph, probe)
    sets_pub = probe.node.create_publisher(FeasibleSetArray, "feasible_sets", LATCHED)
    pose_pub = probe.node.create_publisher(PoseStamped, "robot_pose", POSE)
    wheels = probe.subscribe("wheel_speeds", WheelSpeeds, COMMAND)
    status = probe.subscribe("planner_status", PlannerStatus, STATUS)
    sets_pub.publish(_plan_msg(probe, status=FeasibleSetArray.STATUS_UNREACHABLE))
    probe.node.create_timer(
        0.05,
        lambda: pose_pub.publish(
            pose_stamped(0.3, 0.3, 0.0, probe.node.get_clock().now().to_msg())
        ),
    )
    probe.spin_until(lambda: len(wheels) >= 30, 20.0, "30 commands")
    assert all(w.left == 0.0 and w.right == 0.0 for w in wheels)
    probe.spin_until(
        lambda: any(s.code == PlannerStatus.NO_PLAN for s in status), 10.0, "NO_PLAN status"
    )


def test_out_of_range_parameter_is_refused(graph: Graph, probe: Probe) -> None:
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    _start(graph, probe)
    cli = probe.node.create_client(SetParameters, "/rhc_planner/set_parameters")
    probe.spin_until(lambda: cli.service_is_ready(), 20.0, "the parameter service")

    def set_param(name: str, value: ParameterValue) -> Any:
        fut = cli.call_async(SetParameters.Request(parameters=[Parameter(name=name, value=value)]))
        probe.spin_until(fut.done, 10.0, f"setting {name}")
        return fut.result().results[0]

    bad = set_param(
        "max_wheel_speed", ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=-1.0)
    )
    assert not bad.successful
    bad_solver = set_param(
        "solver", ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="snopt")
    )
    assert not bad_solver.successful
    assert "solver" in bad_solver.reason
    bad_qp = set_param(
        "qp_solver", ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="gurobi")
    )
    assert not bad_qp.successful
    assert "qp_solver" in bad_qp.reason
    bad_iter = set_param(
        "sqp_max_iter", ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=0)
    )
    assert not bad_iter.successful
    ok = set_param(
        "goal_tolerance", ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.1)
    )
    assert ok.successful


def test_each_new_pose_is_solved_and_its_stamp_carried_to_the_wheel_commands(
    graph: Graph, probe: Probe
) -> None:
    """solve_on_pose: poses are sent one at a time, the next only once a wheel command carrying
    the previous pose's stamp arrived (event-based, no timing windows). Every pose gets its own
    trajectory, starting at the pose's stamp, and every moving command is stamped with the stamp
    of a pose that was sent (the pose its trajectory was solved from)."""
    from geometry_msgs.msg import PoseStamped

    from hierplan.ros.convert import stamp_to_seconds
    from hierplan_msgs.msg import BSplineTrajectory, FeasibleSetArray, WheelSpeeds

    # A long period: the timer alone would solve at most every 2 s; a generous pose timeout so
    # a slow solve on a loaded machine still starts at the pose's stamp; no minimum interval
    # between solves (the poses come back to back).
    _start(graph, probe, period=2.0, pose_timeout=10.0, min_solve_interval=0.0)
    sets_pub = probe.node.create_publisher(FeasibleSetArray, "feasible_sets", LATCHED)
    pose_pub = probe.node.create_publisher(PoseStamped, "robot_pose", POSE)
    wheels = probe.subscribe("wheel_speeds", WheelSpeeds, COMMAND)
    trajs = probe.subscribe("trajectory", BSplineTrajectory, TRAJECTORY)
    sets_pub.publish(_plan_msg(probe))
    probe.wait_for_publisher("/trajectory", timeout=30.0)
    sent: list[float] = []

    def send(i: int) -> float:
        stamp = probe.node.get_clock().now().to_msg()
        sent.append(stamp_to_seconds(stamp))
        pose_pub.publish(pose_stamped(0.3 + 0.005 * i, 0.3, 0.0, stamp))
        return sent[-1]

    def commanded(s: float) -> Callable[[], bool]:
        return lambda: any(stamp_to_seconds(w.header.stamp) == s for w in wheels)

    # Until the plan has reached the node a pose is not solved from: resend until one is.
    deadline = time.monotonic() + 60.0
    first = send(0)
    while not commanded(first)():
        assert time.monotonic() < deadline, "no wheel command stamped with a sent pose"
        _spin_quietly(probe, commanded(first), 1.0)
        if not commanded(first)():
            first = send(0)
    lockstep = []
    for i in range(1, 7):
        s = send(i)
        lockstep.append(s)
        probe.spin_until(commanded(s), 60.0, f"a wheel command stamped with pose {i}")

    # The trajectory is published just after its first command: wait for the last one. Its
    # start_time went through float seconds, so it equals the pose stamp to about a microsecond.
    def starts_at(s: float) -> bool:
        return any(abs(stamp_to_seconds(t.start_time) - s) < 1e-5 for t in trajs)

    probe.spin_until(lambda: starts_at(lockstep[-1]), 30.0, "the last pose's trajectory")
    for s in lockstep:
        assert starts_at(s), f"no trajectory starts at the stamp of pose {s:.6f}"
    moving = [w for w in wheels if w.left > 0.0 or w.right > 0.0]
    assert moving
    assert {stamp_to_seconds(w.header.stamp) for w in moving} <= set(sent)
    for w in wheels:
        assert 0.0 <= w.left <= MAX + 1e-12
        assert 0.0 <= w.right <= MAX + 1e-12


def _spin_quietly(probe: Probe, done: Any, timeout: float) -> None:
    """Spin until ``done()`` or ``timeout`` seconds, without failing."""
    end = time.monotonic() + timeout
    while not done() and time.monotonic() < end:
        probe.executor.spin_once(timeout_sec=0.05)


def test_stuck_facing_a_set_edge_it_reports_asks_for_a_plan_and_pivots_in_bounds(
    graph: Graph, probe: Probe
) -> None:
    """Stopped 6 cm in front of the first set's edge, facing it, every solve fails (no
    certifiable trajectory turns on the spot). After ``stuck_time`` the node says so
    (SOLVER_FAILED, "stuck"), publishes a replan request, and pivots clockwise about the
    right wheel (towards the next waypoint) with one wheel stopped and the other at
    ``pivot_speed``; the pose never turns here, so the pivot ends at its time limit."""
    from geometry_msgs.msg import PoseStamped

    from hierplan_msgs.msg import FeasibleSetArray, PlannerStatus, WheelSpeeds

    _start(graph, probe, stuck_time=0.5, pivot_speed=0.05)
    sets_pub = probe.node.create_publisher(FeasibleSetArray, "feasible_sets", LATCHED)
    pose_pub = probe.node.create_publisher(PoseStamped, "robot_pose", POSE)
    wheels = probe.subscribe("wheel_speeds", WheelSpeeds, COMMAND)
    status = probe.subscribe("planner_status", PlannerStatus, STATUS)
    requests = probe.subscribe("replan_request", PlannerStatus, COMMAND)
    sets_pub.publish(_plan_msg(probe))

    def feed() -> None:
        stamp = probe.node.get_clock().now().to_msg()
        pose_pub.publish(pose_stamped(0.3, 0.44, math.pi / 2, stamp))

    probe.node.create_timer(0.05, feed)
    probe.spin_until(lambda: bool(requests), 90.0, "a replan request")
    req = requests[-1]
    assert req.code == PlannerStatus.SOLVER_FAILED
    assert req.node == "/rhc_planner"
    assert req.message.startswith("stuck: ")
    assert "pivoting" in req.message
    assert "clockwise about the right wheel" in req.message
    probe.spin_until(
        lambda: any(s.code == PlannerStatus.SOLVER_FAILED and "stuck" in s.message for s in status),
        10.0,
        "SOLVER_FAILED: stuck",
    )
    probe.spin_until(
        lambda: any(w.left == 0.05 and w.right == 0.0 for w in wheels), 10.0, "the pivot"
    )
    probe.spin_until(
        lambda: any("recovery pivot ended: time limit" in s.message for s in status),
        30.0,
        "the end of the pivot",
    )
    for w in wheels:
        assert 0.0 <= w.left <= MAX + 1e-12
        assert 0.0 <= w.right <= MAX + 1e-12
    # The pivot's commands were only ever (pivot speed, 0) or a stop.
    assert all((w.left, w.right) in ((0.05, 0.0), (0.0, 0.0)) for w in wheels)


def test_a_second_feasible_sets_publisher_cannot_replace_the_plan_being_followed(
    graph: Graph, probe: Probe
) -> None:
    """A stranger's "no path" plan (or any plan) while the global planner's is matched is
    refused as INVALID_INPUT naming the two publishers; the robot keeps driving on the plan it
    had; an undefined plan status is refused too."""
    from geometry_msgs.msg import PoseStamped

    from hierplan_msgs.msg import FeasibleSetArray, PlannerStatus, WheelSpeeds

    _start(graph, probe)
    planner = probe.node.create_publisher(FeasibleSetArray, "feasible_sets", LATCHED)
    pose_pub = probe.node.create_publisher(PoseStamped, "robot_pose", POSE)
    wheels = probe.subscribe("wheel_speeds", WheelSpeeds, COMMAND)
    status = probe.subscribe("planner_status", PlannerStatus, STATUS)
    planner.publish(_plan_msg(probe))
    probe.node.create_timer(
        0.05,
        lambda: pose_pub.publish(
            pose_stamped(0.3, 0.3, 0.0, probe.node.get_clock().now().to_msg())
        ),
    )
    probe.spin_until(lambda: any(w.left > 0 or w.right > 0 for w in wheels), 60.0, "motion")
    bad = _plan_msg(probe)
    bad.status = 77
    planner.publish(bad)
    probe.spin_until(
        lambda: any("undefined status 77" in s.message for s in status), 10.0, "the refusal"
    )
    stranger = probe.node.create_publisher(FeasibleSetArray, "feasible_sets", LATCHED)
    probe.spin_until(
        lambda: probe.node.count_publishers("/feasible_sets") == 2, 10.0, "two publishers"
    )
    stranger.publish(_plan_msg(probe, status=FeasibleSetArray.STATUS_UNREACHABLE))
    probe.spin_until(
        lambda: any(
            s.code == PlannerStatus.INVALID_INPUT
            and "2 publishers on feasible_sets, one global planner allowed" in s.message
            for s in status
        ),
        10.0,
        "INVALID_INPUT naming the two publishers",
    )
    n, k = len(wheels), len(status)
    probe.spin_until(lambda: len(wheels) >= n + 25, 10.0, "25 more commands")
    assert any(w.left > 0 or w.right > 0 for w in wheels[n:]), "the plan was dropped"
    # Only statuses after the refusal: the ones before it include the start's NO_PLAN, and how
    # many came in between depends on timing.
    assert not any(s.code == PlannerStatus.NO_PLAN for s in status[k:])
