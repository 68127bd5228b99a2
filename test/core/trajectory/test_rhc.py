"""Receding horizon: clamping, no plan, failed solves -> fallback then controlled stop, goal."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierplan.kinematics import Pose2D, step
from hierplan.trajectory import (
    PlanInputError,
    PlannerState,
    RecedingHorizonPlanner,
    RHCConfig,
    clamp_wheels,
    min_clearance,
    simulate,
)
from hierplan.world import Robot
from test.core.trajectory.worlds import L_SETS, L_WAYPOINTS, box, l_world

ROBOT = Robot()


@given(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True))
@settings(max_examples=200)
def test_clamped_commands_are_always_within_the_limits(ul: float, ur: float) -> None:
    for robot in (ROBOT, Robot(min_wheel_speed=0.02)):
        cl, cr = clamp_wheels(ul, ur, robot)
        if (cl, cr) != (0.0, 0.0):
            assert robot.min_wheel_speed <= cl <= robot.max_wheel_speed
            assert robot.min_wheel_speed <= cr <= robot.max_wheel_speed


def test_clamp_examples() -> None:
    assert clamp_wheels(float("nan"), 0.1, ROBOT) == (0.0, 0.0)
    assert clamp_wheels(-0.3, 0.9, ROBOT) == (0.0, ROBOT.max_wheel_speed)
    assert clamp_wheels(0.05, 0.06, ROBOT) == (0.05, 0.06)


def test_no_plan_means_zero_wheels() -> None:
    rhc = RecedingHorizonPlanner(ROBOT)
    rep = rhc.step(0.0, (0.3, 0.3, 0.0))
    assert rep.state is PlannerState.NO_PLAN
    assert rhc.command(0.0) == (0.0, 0.0)


def test_bad_plan_and_pose_are_refused() -> None:
    rhc = RecedingHorizonPlanner(ROBOT)
    with pytest.raises(PlanInputError, match="no feasible sets"):
        rhc.set_plan([], L_WAYPOINTS)
    with pytest.raises(PlanInputError, match="at least 2 waypoints"):
        rhc.set_plan(L_SETS, [[0.3, 0.3]])
    rhc.set_plan(L_SETS, L_WAYPOINTS)
    with pytest.raises(PlanInputError, match="finite"):
        rhc.step(0.0, (float("nan"), 0.3, 0.0))
    with pytest.raises(PlanInputError, match="period"):
        RecedingHorizonPlanner(ROBOT, RHCConfig(period=0.0))


def test_failed_solves_follow_the_last_plan_then_stop_in_a_controlled_way() -> None:
    cfg = RHCConfig()
    rhc = RecedingHorizonPlanner(ROBOT, cfg)
    rhc.set_plan(L_SETS, L_WAYPOINTS)
    pose = Pose2D(0.3, 0.3, 0.0)
    rep = rhc.step(0.0, (pose.x, pose.y, pose.theta))
    assert rep.state is PlannerState.OK
    # Replace the plan by sets the robot cannot be in: every later solve is infeasible.
    far = box(3.0, 3.4, 3.0, 3.4)
    rhc.set_plan([far, box(3.2, 3.6, 3.0, 3.4)], [[3.1, 3.1], [3.5, 3.3]])
    states = []
    cmds = []
    t = 0.0
    for k in range(1, 80):
        for i in range(5):
            ts = t + 0.02 * i
            ul, ur = rhc.command(ts)
            cmds.append((ul, ur))
            pose = step(pose, ul, ur, ROBOT.wheel_separation, 0.02)
        t = 0.1 * k
        rep = rhc.step(t, (pose.x, pose.y, pose.theta))
        states.append(rep.state)
        assert "solve failed" in rep.message
    # First it keeps following the certified trajectory, then it stops.
    assert states[0] is PlannerState.FALLBACK
    assert PlannerState.STOPPING in states
    assert states.index(PlannerState.STOPPING) > 5
    c = np.array(cmds)
    assert np.all((c >= ROBOT.min_wheel_speed) & (c <= ROBOT.max_wheel_speed))
    assert rhc.command(t) == (0.0, 0.0)
    # The stop was gradual: the speed fell over several command periods, not in one jump.
    v = c.mean(axis=1)
    drops = np.diff(v)
    assert drops.min() > -0.5 * ROBOT.max_wheel_speed
    # ... and it never left the original corridor's sets while doing so.
    assert L_SETS[0].contains((pose.x, pose.y), tol=5e-3) or L_SETS[1].contains(
        (pose.x, pose.y), tol=5e-3
    )


def test_first_solve_failing_means_no_motion() -> None:
    rhc = RecedingHorizonPlanner(ROBOT)
    rhc.set_plan([box(3.0, 3.4, 3.0, 3.4)], [[3.1, 3.1], [3.3, 3.3]])
    rep = rhc.step(0.0, (0.3, 0.3, 0.0))
    assert rep.state is PlannerState.STOPPING
    assert rhc.command(0.05) == (0.0, 0.0)


@pytest.mark.parametrize("theta", [0.0, math.pi])
def test_closed_loop_on_the_l_corridor_reaches_the_goal(theta: float) -> None:
    world = l_world(theta)
    res = simulate(world, L_SETS, [(0.3, 0.3), *L_WAYPOINTS[1:]])
    assert res.reached_goal, res.message
    xy = np.array([(s.x, s.y) for s in res.samples])
    assert min_clearance(world, xy) >= world.robot.radius
    gaps = np.diff([s.t for s in res.samples])
    assert gaps.max() <= 0.05 + 1e-9
    u = np.array([(s.u_left, s.u_right) for s in res.samples])
    assert u.min() >= 0.0
    assert u.max() <= world.robot.max_wheel_speed
    end = res.samples[-1]
    assert math.hypot(end.x - 1.75, end.y - 1.8) < 0.1


def test_steps_stopped_by_the_sqp_iteration_limit_are_followed_only_when_certified() -> None:
    # Two SQP iterations are too few for many steps of this run: those that stop at the limit
    # and pass the certificate are followed (the next step goes on from them), the others go
    # to IPOPT. Either way, every followed plan is certified and the robot reaches the goal.
    from hierplan.trajectory import OCPConfig
    from hierplan.trajectory.certificate import certify

    world = l_world(0.0)
    cfg = RHCConfig(ocp=OCPConfig(sqp_max_iter=2))
    res = simulate(world, L_SETS, [(0.3, 0.3), *L_WAYPOINTS[1:]], cfg)
    assert res.reached_goal, res.message
    stopped = [r for r in res.reports if r.solver_status == "Maximum_Iterations_Exceeded"]
    assert stopped, "no step stopped at the iteration limit: the test does not test it"
    for rep in stopped:
        assert rep.state is PlannerState.OK
        assert rep.trajectory is not None
        sets = [L_SETS[k] for k in rep.piece_sets]
        assert certify(rep.trajectory, sets, world.robot).ok
    xy = np.array([(s.x, s.y) for s in res.samples])
    assert min_clearance(world, xy) >= world.robot.radius


def test_ipopt_runs_only_after_the_sqp_failed_on_every_variant() -> None:
    # One SQP iteration cannot plan the turn from rest facing away from the path: every
    # variant fails with the SQP alone, then IPOPT plans it (and says so in the status).
    from hierplan.trajectory import OCPConfig

    calls: list[str | None] = []
    rhc = RecedingHorizonPlanner(ROBOT, RHCConfig(ocp=OCPConfig(sqp_max_iter=1)))
    solve = rhc.ocp.solve

    def spy(*args: object, **kwargs: object) -> object:
        calls.append(kwargs.get("backend"))  # type: ignore[arg-type]
        return solve(*args, **kwargs)  # type: ignore[arg-type]

    rhc.ocp.solve = spy  # type: ignore[method-assign]
    rhc.set_plan(L_SETS, L_WAYPOINTS)
    rep = rhc.step(0.0, (0.3, 0.3, math.pi))
    assert rep.state is PlannerState.OK, rep.message
    assert "IPOPT, after the SQP failed on every variant" in rep.solver_status
    first_ipopt = calls.index("ipopt")
    assert first_ipopt >= 1
    assert set(calls[:first_ipopt]) == {"sqpmethod"}
    assert set(calls[first_ipopt:]) == {"ipopt"}


def _driven_off_curve(robot: Robot, theta: float, motor_accel: float) -> tuple[float, float]:
    """One plan from rest at ``theta`` in the L corridor, its 50 Hz commands driven by motors
    that ramp at ``motor_accel`` (1 ms steps, exact arcs): the largest distance (m) of the
    driven robot from the planned curve over 3 s, and the largest command step (m/s)."""
    rhc = RecedingHorizonPlanner(robot)
    rhc.set_plan(L_SETS, L_WAYPOINTS)
    rep = rhc.step(0.0, (0.3, 0.3, theta))
    assert rep.state is PlannerState.OK
    traj = rep.trajectory
    assert traj is not None
    curve = traj.local(np.linspace(0.0, traj.basis.horizon, 8001))
    pose = Pose2D(0.3, 0.3, theta)
    ml = mr = 0.0
    worst = 0.0
    last = (0.0, 0.0)
    jump = 0.0
    for k in range(150):
        cl, cr = rhc.command(0.02 * k)
        jump = max(jump, abs(cl - last[0]), abs(cr - last[1]))
        last = (cl, cr)
        for _ in range(20):
            ml += float(np.clip(cl - ml, -motor_accel * 1e-3, motor_accel * 1e-3))
            mr += float(np.clip(cr - mr, -motor_accel * 1e-3, motor_accel * 1e-3))
            pose = step(pose, ml, mr, robot.wheel_separation, 1e-3)
        worst = max(worst, float(np.min(np.hypot(*(curve - [pose.x, pose.y]).T))))
    return worst, jump


@pytest.mark.parametrize("theta", [math.pi, 2.0, -2.5, 1.5])
def test_a_hard_turn_from_rest_is_launched_along_the_certified_curve(theta: float) -> None:
    # From rest facing away from the path the plan turns hard at once. Its commands are
    # launched (both wheels scaled up at the motors' rate), so motors that ramp at
    # max_wheel_acceleration drive the planned curve, only later: the robot stays on it.
    off, jump = _driven_off_curve(ROBOT, theta, ROBOT.max_wheel_acceleration)
    # (What is left comes from the plan's own wheel accelerations, which may exceed the ramp.)
    assert off < 2e-3, f"the driven robot is {off:.4f} m off the planned curve"
    assert jump <= ROBOT.max_wheel_acceleration * 0.02 * 1.5


def test_a_plan_not_launched_for_its_motors_leaves_the_curve() -> None:
    # The failure the launch prevents (a 25-obstacle world's robot stopped 1 mm from the field
    # edge): planned as if the motors could jump, the same ramp-limited motors leave the curve.
    fast = Robot(max_wheel_acceleration=1e3)
    off, jump = _driven_off_curve(fast, 1.5, ROBOT.max_wheel_acceleration)
    assert off > 1e-2
    assert jump > 0.1


def test_the_launch_starts_where_the_motors_are() -> None:
    from hierplan.trajectory.rhc import launch_scale

    # From rest: the largest scale whose first command is one ramp step from (0, 0).
    assert launch_scale((0.1, 0.15), (0.0, 0.0), 0.012) == pytest.approx(0.08)
    # Already close: full scale (no launch needed).
    assert launch_scale((0.1, 0.1), (0.095, 0.105), 0.012) == 1.0
    # No common scale reaches both wheels (one would have to rise, the other fall): no launch.
    assert launch_scale((0.15, 0.0), (0.0, 0.1), 0.012) == 1.0
