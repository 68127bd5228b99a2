"""The safety filter's decisions (ROS-free): clear commands pass bit-identical, a command that
would bring the disc within the safety distance inside the braking horizon is limited or
stopped, a robot already too close may turn away or leave, and bad inputs stop the robot."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hierplan.geometry import ConvexPolygon
from hierplan.kinematics import Pose2D, step
from hierplan.safety import (
    FilterConfig,
    PredictedObstacle,
    SafetyConfigError,
    SafetyFilter,
    motor_deceleration,
)
from hierplan.status import Status
from hierplan.terk.motor import DriveConfig
from hierplan.world import SAFETY_MARGIN, Robot

ROBOT = Robot()
VMAX = ROBOT.max_wheel_speed
FIELD = (3.0, 2.0)
#: A wall across the field at x in [1.0, 1.2].
WALL = [[1.0, 0.2], [1.2, 0.2], [1.2, 1.8], [1.0, 1.8]]


def make(x: float, y: float, theta: float, obstacles: list[list[list[float]]] | None = None,
         bound: float = 0.0) -> SafetyFilter:  # fmt: skip
    f = SafetyFilter(ROBOT, FIELD)
    f.on_obstacles([WALL] if obstacles is None else obstacles, outline_bound=bound)
    assert f.on_pose(x, y, theta, 0.0) is None
    return f


def drive(f: SafetyFilter, pose: Pose2D, left: float, right: float, seconds: float) -> Pose2D:
    """Closed loop at 50 Hz with ramp-limited motors (the Qwerk's), the filter in between."""
    a = motor_deceleration(DriveConfig())
    vl = vr = 0.0
    t = 0.0
    out = (0.0, 0.0)
    for i in range(round(seconds / 0.01)):
        if i % 2 == 0:
            f.on_pose(pose.x, pose.y, pose.theta, t)
            o = f.on_command(left, right, t)
            out = (o.left, o.right)
        nl = vl + max(-a * 0.01, min(a * 0.01, out[0] - vl))
        nr = vr + max(-a * 0.01, min(a * 0.01, out[1] - vr))
        pose = step(pose, 0.5 * (vl + nl), 0.5 * (vr + nr), ROBOT.wheel_separation, 0.01)
        vl, vr = nl, nr
        t += 0.01
    return pose


def test_the_default_deceleration_is_the_qwerks_ramp_and_the_distance_is_inside_the_margin() -> (
    None
):
    assert motor_deceleration(DriveConfig()) == pytest.approx(0.623, abs=1e-3)
    assert 0 < FilterConfig().safety_distance < SAFETY_MARGIN


def test_a_clear_command_passes_bit_identical() -> None:
    f = make(0.5, 1.0, math.pi)  # facing away from the wall
    for left, right in [(0.1, 0.1), (VMAX, 0.0931), (0.05, 0.1234567890123)]:
        out = f.on_command(left, right, 0.01)
        assert (out.left, out.right) == (left, right)
        assert out.left is left
        assert out.right is right
        assert not out.changed
        assert out.status is Status.OK
        assert out.scale == 1.0
    assert f.stats.interventions == 0
    assert f.stats.commands == 3


def test_full_speed_into_a_wall_is_stopped_before_the_safety_distance() -> None:
    f = make(0.3, 1.0, 0.0)
    end = drive(f, Pose2D(0.3, 1.0, 0.0), VMAX, VMAX, 10.0)
    clearance = 1.0 - end.x - ROBOT.radius
    assert clearance > 0.0  # never touches
    assert clearance >= FilterConfig().safety_distance - 1e-3
    assert clearance < 0.02  # and drives close before stopping (minimally invasive)
    assert f.stats.interventions > 0
    assert f.stats.stops > 0
    out = f.on_command(VMAX, VMAX, 10.0)
    assert (out.left, out.right) == (0.0, 0.0)
    assert out.status is Status.INVALID_INPUT
    assert "obstacle 0" in out.message


def test_a_command_heading_into_the_wall_within_the_horizon_is_limited() -> None:
    f = make(0.3, 1.0, 0.0)
    drive(f, Pose2D(0.3, 1.0, 0.0), VMAX, VMAX, 0.5)  # up to speed, far from the wall
    f.on_pose(1.0 - ROBOT.radius - 0.03, 1.0, 0.0, 0.5)  # 3 cm from the wall at full speed
    out = f.on_command(VMAX, VMAX, 0.5)
    assert out.changed
    assert out.kind in ("limited", "stopped")
    assert out.left == pytest.approx(out.right)  # the same (straight) curvature
    assert out.left < VMAX


def test_limiting_keeps_the_curvature() -> None:
    f = make(0.3, 1.0, 0.0)
    drive(f, Pose2D(0.3, 1.0, 0.0), VMAX, VMAX, 0.5)
    f.on_pose(1.0 - ROBOT.radius - 0.03, 1.0, 0.0, 0.5)
    out = f.on_command(0.15, 0.12, 0.5)
    assert out.kind == "limited", out
    assert out.left / out.right == pytest.approx(0.15 / 0.12)


def test_turning_on_the_spot_and_driving_away_stay_allowed_inside_the_safety_distance() -> None:
    f = make(1.0 - ROBOT.radius - 0.002, 1.0, 0.0)  # 2 mm from the wall, facing it
    ahead = f.on_command(0.05, 0.05, 0.01)
    assert (ahead.left, ahead.right) == (0.0, 0.0)
    reversing = Robot(min_wheel_speed=-VMAX)
    f = SafetyFilter(reversing, FIELD)
    f.on_obstacles([WALL])
    f.on_pose(1.0 - ROBOT.radius - 0.002, 1.0, 0.0, 0.0)
    spin = f.on_command(-0.05, 0.05, 0.01)
    assert not spin.changed, spin  # the centre does not move: clearance kept
    f = make(1.0 - ROBOT.radius - 0.002, 1.0, math.pi / 2)  # wall on its right
    pivot = f.on_command(0.0, 0.05, 0.01)  # a non-reversing robot pivots left, away
    assert not pivot.changed, pivot
    f = make(1.0 - ROBOT.radius - 0.002, 1.0, math.pi)  # facing away
    away = f.on_command(VMAX, VMAX, 0.01)
    assert not away.changed, away
    f = make(1.0 - ROBOT.radius - 0.002, 1.0, math.pi / 2)  # along the wall, curving away
    curve = f.on_command(0.14, 0.15, 0.01)
    assert not curve.changed, curve


def test_the_outline_bound_grows_the_obstacles() -> None:
    x = 1.0 - ROBOT.radius - 0.02  # 2 cm from the wall's pieces
    plain = make(x, 1.0, 0.0)
    assert not plain.on_command(0.02, 0.02, 0.01).changed
    grown = make(x, 1.0, 0.0, bound=0.03)  # the real wall may reach 3 cm beyond: inside
    assert grown.on_command(0.02, 0.02, 0.01).changed


def test_the_field_edge_counts_as_an_obstacle() -> None:
    f = make(ROBOT.radius + 0.01, 1.0, math.pi, obstacles=[])  # 1 cm from the left edge
    drive(f, Pose2D(ROBOT.radius + 0.5, 1.0, math.pi), VMAX, VMAX, 0.5)
    f.on_pose(ROBOT.radius + 0.02, 1.0, math.pi, 0.5)
    out = f.on_command(VMAX, VMAX, 0.5)
    assert out.changed
    assert "field edge" in out.message
    end = drive(make(0.5, 1.0, math.pi, obstacles=[]), Pose2D(0.5, 1.0, math.pi), VMAX, VMAX, 8)
    assert end.x - ROBOT.radius > 0.0


def test_no_pose_a_stale_pose_and_no_map_stop_the_robot() -> None:
    f = SafetyFilter(ROBOT, FIELD)
    f.on_obstacles([WALL])
    out = f.on_command(0.1, 0.1, 0.0)
    assert (out.left, out.right, out.status, out.kind) == (0.0, 0.0, Status.NO_POSE, "no_pose")
    f.on_pose(0.5, 1.0, math.pi, 0.0)
    assert not f.on_command(0.1, 0.1, 0.1).changed
    stale = f.on_command(0.1, 0.1, 0.1 + FilterConfig().pose_timeout + 0.01)
    assert (stale.left, stale.right, stale.status) == (0.0, 0.0, Status.STALE_INPUT)
    nomap = SafetyFilter(ROBOT, FIELD)
    nomap.on_pose(0.5, 1.0, 0.0, 0.0)
    out = nomap.on_command(0.1, 0.1, 0.0)
    assert (out.left, out.right, out.status) == (0.0, 0.0, Status.NO_PLAN)
    # A zero command is a stop whatever the inputs: passed as it is, not an intervention.
    assert not SafetyFilter(ROBOT, FIELD).on_command(0.0, 0.0, 0.0).changed


def test_tick_stops_a_held_command_once_the_pose_goes_stale() -> None:
    f = make(0.5, 1.0, math.pi)  # pose stamped 0
    timeout = FilterConfig().pose_timeout
    assert not f.on_command(0.1, 0.1, timeout - 0.1).changed
    assert f.tick(timeout - 0.05) is None  # still fresh and clear: nothing to send
    late = f.tick(timeout + 0.05)
    assert late is not None
    assert (late.left, late.right) == (0.0, 0.0)
    assert late.status is Status.STALE_INPUT
    assert f.tick(timeout + 0.1) is None  # already stopped
    # A command older than command_timeout is the bridge watchdog's, not re-sent from here.
    g = make(0.5, 1.0, math.pi)
    g.on_command(0.1, 0.1, 0.0)
    assert g.tick(FilterConfig().command_timeout + 0.01) is None


@pytest.mark.parametrize(
    ("left", "right"), [(math.nan, 0.1), (0.1, math.inf), (-math.inf, -math.inf)]
)
def test_nan_and_inf_stop_and_say_so(left: float, right: float) -> None:
    f = make(0.5, 1.0, math.pi)
    out = f.on_command(left, right, 0.01)
    assert (out.left, out.right) == (0.0, 0.0)
    assert out.status is Status.INVALID_INPUT
    assert "non-finite" in out.message
    assert f.stats.by_kind == {"non_finite": 1}


def test_two_publishers_stop_the_robot() -> None:
    f = make(0.5, 1.0, math.pi)
    out = f.on_command(0.1, 0.1, 0.01, publishers=2)
    assert (out.left, out.right) == (0.0, 0.0)
    assert "2 publishers" in out.message
    assert not f.on_command(0.1, 0.1, 0.02, publishers=1).changed


def test_bad_map_and_pose_are_refused_and_change_nothing() -> None:
    f = make(0.5, 1.0, 0.0)
    assert "outline_bound" in (f.on_obstacles([WALL], outline_bound=math.nan) or "")
    assert "obstacle 7" in (f.on_obstacles([[[0, 0], [1, 1], [2, 2]]], ids=[7]) or "")
    assert "empty" in (f.on_obstacles([]) or "")
    assert "non-finite" in (f.on_pose(math.nan, 1.0, 0.0, 1.0) or "")
    # The wall is still there: driving at it is still limited.
    f.on_pose(1.0 - ROBOT.radius - 0.004, 1.0, 0.0, 0.0)
    assert f.on_command(0.1, 0.1, 0.0).changed


def test_a_predicted_moving_obstacle_in_the_way_limits_the_command() -> None:
    f = make(0.5, 1.0, 0.0, obstacles=[])
    box = ConvexPolygon.from_vertices([[0.62, 0.9], [0.72, 0.9], [0.72, 1.1], [0.62, 1.1]])
    f.on_predicted([PredictedObstacle(9, lambda t: box.translated(-0.2 * t, 0.0))])
    out = f.on_command(VMAX, VMAX, 0.0)
    assert out.changed
    assert "moving obstacle 9" in out.message
    f.on_predicted([PredictedObstacle(9, lambda t: None)])  # gone
    assert not f.on_command(VMAX, VMAX, 0.01).changed


def test_bad_settings_are_refused() -> None:
    with pytest.raises(SafetyConfigError, match="safety_distance"):
        FilterConfig(safety_distance=-0.01)
    with pytest.raises(SafetyConfigError, match="dt"):
        FilterConfig(dt=0.0)
    with pytest.raises(SafetyConfigError, match="bisection_steps"):
        FilterConfig(bisection_steps=0)
    with pytest.raises(SafetyConfigError, match="field_size"):
        SafetyFilter(ROBOT, (math.nan, 1.0))


speeds = st.floats(allow_nan=True, allow_infinity=True, width=64)


@given(
    left=speeds,
    right=speeds,
    x=st.floats(0.0, 3.0),
    y=st.floats(0.0, 2.0),
    theta=st.floats(-math.pi, math.pi),
)
def test_no_output_is_ever_out_of_bounds(
    left: float, right: float, x: float, y: float, theta: float
) -> None:
    f = make(x, y, theta)
    out = f.on_command(left, right, 0.01)
    assert math.isfinite(out.left)
    assert math.isfinite(out.right)
    assert (out.left, out.right) == (0.0, 0.0) or all(
        ROBOT.min_wheel_speed <= v <= ROBOT.max_wheel_speed for v in (out.left, out.right)
    )
    assert out.changed or (out.left, out.right) == (left, right)


def _delayed_loop(latency: float, pose_age: float, decide_every: float, seconds: float) -> float:
    """Full speed ahead into WALL through a filter whose outputs reach ramp-limited motors
    ``latency`` s late and which sees poses ``pose_age`` s old, deciding every
    ``decide_every`` s; returns the least clearance of the disc to the wall (m)."""
    cfg = FilterConfig(latency=0.1, pose_lag=0.0)
    f = SafetyFilter(ROBOT, FIELD, cfg)
    f.on_obstacles([WALL])
    a = motor_deceleration(DriveConfig())
    h = 0.01
    pose = Pose2D(0.5, 1.0, 0.0)
    vl = vr = 0.0
    poses: list[tuple[float, Pose2D]] = []
    sent: list[tuple[float, float, float]] = []  # send time, left, right
    least = math.inf
    every = round(decide_every / h)
    for i in range(round(seconds / h)):
        t = i * h
        poses.append((t, pose))
        if i % every == 0:
            old = [p for p in poses if p[0] <= t - pose_age + 1e-9]
            if old:
                f.on_pose(old[-1][1].x, old[-1][1].y, old[-1][1].theta, old[-1][0])
            o = f.on_command(VMAX, VMAX, t)
            sent.append((t, o.left, o.right))
        due = [s for s in sent if s[0] + latency <= t + 1e-9]
        tl, tr = (due[-1][1], due[-1][2]) if due else (0.0, 0.0)
        nl = vl + max(-a * h, min(a * h, tl - vl))
        nr = vr + max(-a * h, min(a * h, tr - vr))
        pose = step(pose, 0.5 * (vl + nl), 0.5 * (vr + nr), ROBOT.wheel_separation, h)
        vl, vr = nl, nr
        least = min(least, 1.0 - pose.x - ROBOT.radius)
    return least


@pytest.mark.parametrize("latency", [0.0, 0.05, 0.1])
@pytest.mark.parametrize("pose_age", [0.0, 0.1, 0.2])
def test_braking_from_an_old_pose_counts_the_speeds_the_motors_had_since_that_pose(
    latency: float, pose_age: float
) -> None:
    # Commands reach the motors up to the stated latency late and every pose is old: the
    # prediction must run the motors through the outputs as they were in force since the pose
    # (not the speeds estimated for now over the whole age), or the robot reaches the wall.
    least = _delayed_loop(latency, pose_age, decide_every=0.1, seconds=6.0)
    assert least >= FilterConfig().safety_distance - 1e-3


def test_full_speed_right_after_a_stop_never_closes_in() -> None:
    # The commander keeps pushing full speed after the filter stopped the robot: whatever it
    # lets through from rest must keep the disc clear, with late motors and old poses.
    least = _delayed_loop(latency=0.1, pose_age=0.2, decide_every=0.1, seconds=12.0)
    assert least >= FilterConfig().safety_distance - 1e-3


def test_the_hold_stretches_to_the_longest_recent_gap_between_decisions() -> None:
    # A filter called late cannot brake in between: the command it passes must stay safe
    # until the next call, so after a long gap it keeps farther away.
    late = _delayed_loop(latency=0.05, pose_age=0.1, decide_every=0.3, seconds=6.0)
    assert late >= FilterConfig().safety_distance - 1e-3
