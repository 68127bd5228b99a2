"""The mid-level executive without ROS: solve-or-skip, stale and jumping poses, plan intake,
the end-of-trajectory stop, stuck detection with the recovery pivot and the replan request."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from hierplan.geometry import ConvexPolygon
from hierplan.status import Status
from hierplan.trajectory import (
    Follower,
    FollowerConfig,
    PlannerState,
    RHCConfig,
    Trigger,
    condition_waypoints,
    pivot_centre,
    plan_pivot,
    plan_size_problem,
)
from hierplan.trajectory.errors import PlanInputError
from hierplan.world import Robot
from test.core.trajectory.worlds import L_SETS, L_WAYPOINTS

ROBOT = Robot()


def _approx(pts: list[tuple[float, float]]) -> object:
    return [pytest.approx(p) for p in pts]


MAX = ROBOT.max_wheel_speed


@pytest.fixture(scope="module")
def follower() -> Follower:
    """One warmed-up follower (building the solvers costs seconds); tests re-plan it."""
    f = Follower(ROBOT, FollowerConfig(stuck_time=0.5, pivot_speed=0.05))
    f.warm_up()
    return f


def _fresh(f: Follower, **rules: object) -> Follower:
    """``f``'s planner with new rules and a clean slate (no pose, no plan)."""
    cfg = FollowerConfig(**{"stuck_time": 0.5, "pivot_speed": 0.05, **rules})  # type: ignore[arg-type]
    g = Follower(ROBOT, cfg, planner=f.planner)
    f.planner.halt()
    return g


def test_grid_waypoints_collapse_and_the_first_target_is_ahead() -> None:
    cells = [(0.05 * i, 0.0) for i in range(6)]
    cells += [(0.25 + 0.05 * i, 0.05 * i) for i in range(1, 5)]
    cells += [(0.45 + 0.05 * i, 0.2) for i in range(1, 6)]
    out = condition_waypoints(cells, tolerance=0.01, lookahead=0.0)
    assert out == _approx([(0.0, 0.0), (0.25, 0.0), (0.45, 0.2), (0.7, 0.2)])
    ahead = condition_waypoints(cells, tolerance=0.01, lookahead=0.3)
    assert ahead == _approx([(0.0, 0.0), (0.45, 0.2), (0.7, 0.2)])
    assert condition_waypoints(cells, 0.01, 10.0) == _approx([(0.0, 0.0), (0.7, 0.2)])
    assert condition_waypoints(cells, 0.0, 0.0) == _approx(cells)
    corners = [(0.25, 0.25), (1.0, 0.9), (2.0, 1.0), (3.4, 2.19)]
    assert condition_waypoints(corners, 0.03, 0.0) == _approx(corners)


def test_no_plan_then_no_pose_then_a_solve_then_a_stale_pose_stops(follower: Follower) -> None:
    f = _fresh(follower)
    out = f.tick(0.0)
    assert out.status is Status.NO_PLAN
    assert out.command is not None
    assert (out.command.left, out.command.right) == (0.0, 0.0)
    f.on_plan(L_SETS, L_WAYPOINTS, plan_id=1)
    assert f.tick(0.0).status is Status.NO_POSE
    assert f.on_pose((0.3, 0.3, 0.0), stamp=0.0, now=0.0, tag="pose-0") is True
    out = f.tick(0.0, Trigger.POSE)
    assert out.solved
    assert out.status is Status.OK
    assert out.trajectory is not None
    assert out.command is not None
    assert out.command.tag == "pose-0"
    cmd = f.command(0.5)
    assert cmd.tag == "pose-0"
    assert 0.0 <= cmd.left <= MAX
    assert 0.0 <= cmd.right <= MAX
    assert cmd.left + cmd.right > 0
    # The same pose is never solved twice; a pose right after a solve is skipped.
    assert not f.tick(0.01, Trigger.POSE).solved
    assert f.on_pose((0.3, 0.3, 0.0), stamp=0.02, now=0.02) is False
    # Received long ago: the wheels stop at once, and the next decision says why.
    cmd = f.command(0.02 + f.config.pose_timeout + 0.01)
    assert (cmd.left, cmd.right, cmd.tag) == (0.0, 0.0, None)
    out = f.tick(0.02 + f.config.pose_timeout + 0.02)
    assert out.status is Status.STALE_INPUT
    assert "s old" in out.message
    # Received now but measured long ago (a lagging camera): stale too.
    f.on_pose((0.3, 0.3, 0.0), stamp=1.0, now=3.0)
    out = f.tick(3.0)
    assert out.status is Status.STALE_INPUT
    assert "measured" in out.message


def test_a_bad_plan_never_replaces_a_good_one_but_unreachable_stops(follower: Follower) -> None:
    f = _fresh(follower)
    f.on_plan(L_SETS, L_WAYPOINTS, plan_id=1)
    f.on_pose((0.3, 0.3, 0.0), 0.0, 0.0)
    assert f.tick(0.0, Trigger.POSE).status is Status.OK
    for sets, wps in (([], L_WAYPOINTS), (L_SETS, [(0.3, 0.3)]), (L_SETS, [(0.3, math.nan)] * 2)):
        out = f.on_plan(sets, wps, plan_id=2)
        assert out.status is Status.INVALID_INPUT
        assert "keeping the last valid plan" in out.message
        assert f.plan_id == 1
    assert max(f.command(0.3).left, f.command(0.3).right) > 0.0
    out = f.on_plan([], [], plan_id=3, reachable=False)
    assert out.status is Status.NO_PLAN
    assert f.plan_id == 3
    assert (f.command(0.3).left, f.command(0.3).right) == (0.0, 0.0)
    assert f.tick(0.35).status is Status.NO_PLAN


def test_plan_size_limits_are_checked_before_any_geometry() -> None:
    assert plan_size_problem(3, [4, 5, 6], 10) == ""
    assert "vertices" in plan_size_problem(1, [10_000], 2)
    assert "feasible sets" in plan_size_problem(100_000, [], 2)
    assert "waypoints" in plan_size_problem(1, [4], 10**6)


def test_a_jumping_pose_is_held_until_a_second_one_confirms_it(follower: Follower) -> None:
    f = _fresh(follower)
    f.on_plan(L_SETS, L_WAYPOINTS, plan_id=1)
    f.on_pose((0.3, 0.3, 0.0), 0.0, 0.0)
    f.tick(0.0, Trigger.POSE)
    # 1.2 m in 0.1 s: impossible at 0.15 m/s, held as suspect; the last good pose stays.
    assert f.on_pose((1.5, 0.3, 0.0), 0.1, 0.1) is False
    assert f.status[0] is Status.INVALID_INPUT
    assert "jumped" in f.status[1]
    # A second pose far from the suspect one is suspect again.
    assert f.on_pose((0.31, 0.3, 0.0), 0.2, 0.2) is True  # consistent with the last good pose
    assert f.on_pose((1.6, 0.5, 0.0), 0.3, 0.3) is False
    # Confirmed by the next pose next to it: accepted.
    assert f.on_pose((1.6, 0.51, 0.0), 0.4, 0.4) is True
    out = f.tick(0.4, Trigger.POSE)
    assert out.report is not None
    # Non-finite input is refused, never raised.
    assert f.on_pose((math.nan, 0.0, 0.0), 0.5, 0.5) is False
    assert f.status[0] is Status.INVALID_INPUT


def test_commands_stop_on_the_curve_at_the_end_of_the_followed_trajectory(
    follower: Follower,
) -> None:
    planner = follower.planner
    planner.set_plan(L_SETS, L_WAYPOINTS)
    planner.halt()
    rep = planner.step(0.0, (0.3, 0.3, 0.0))
    assert rep.state is PlannerState.OK
    traj = planner.trajectory
    assert traj is not None
    end, ts = traj.end_time, planner.config.stop_time
    times = [end - 0.6 + 0.02 * k for k in range(80)]
    cmds = [planner.command(t) for t in times]
    speeds = [0.5 * (left + right) for left, right in cmds]
    started = next(i for i, t in enumerate(times) if t > end - 0.5 * ts)
    assert planner.ending(times[started])
    assert not planner.ending(times[started - 1])
    assert all(b <= a + 1e-9 for a, b in zip(speeds[started:], speeds[started + 1 :], strict=False))
    assert all(c == (0.0, 0.0) for c, t in zip(cmds, times, strict=True) if t >= end + 0.5 * ts)
    dt = 0.02
    driven = sum(dt * v for v in speeds[started:])
    tau0 = times[started] - traj.start_time
    taus = np.linspace(tau0, traj.basis.horizon, 400)
    rest = float(np.trapezoid([np.hypot(*traj.local(float(u), 1)) for u in taus], taus))
    assert driven <= rest + 0.004, f"drove {driven:.4f} m, only {rest:.4f} m of curve left"
    for left, right in cmds:
        assert 0.0 <= left <= MAX + 1e-12
        assert 0.0 <= right <= MAX + 1e-12
    # A new trajectory ends the stop.
    rep = planner.step(end - 0.3, (1.0, 0.3, 0.0))
    if rep.state is PlannerState.OK:
        assert not planner.ending(end - 0.2)
        assert sum(planner.command(end - 0.2)) > 0.0


def test_stuck_facing_a_set_edge_it_asks_for_a_plan_and_pivots_inside_the_set(
    follower: Follower,
) -> None:
    """Stopped 6 cm in front of the first set's edge and facing it, every solve fails; after
    ``stuck_time`` the follower says so, asks for a replan and pivots clockwise about the right
    wheel (towards the next waypoint), one wheel stopped; the pose never turns here, so the
    pivot ends at its time limit and the next solve starts from rest."""
    sets = [ConvexPolygon.from_vertices([[0.1, 0.1], [2.0, 0.1], [2.0, 0.5], [0.1, 0.5]]),
            L_SETS[1]]  # fmt: skip
    f = _fresh(follower)
    f.on_plan(sets, [(0.3, 0.44), (1.72, 0.32), (1.75, 1.8)], plan_id=1)
    pose = (0.3, 0.44, math.pi / 2)
    replans = []
    wheels = set()
    t = 0.0
    while t < 30.0 and not any("recovery pivot ended" in m for m in [f.status[1]]):
        f.on_pose(pose, t, t)
        out = f.tick(t)
        if out.replan is not None:
            replans.append(out.replan.reason)
        for k in range(5):
            c = f.command(t + 0.02 * k)
            wheels.add((c.left, c.right))
        t += 0.1
    assert replans, "no replan request"
    assert replans[0].startswith("stuck: ")
    assert "clockwise about the right wheel" in replans[0]
    assert "recovery pivot ended: time limit" in f.status[1]
    assert wheels <= {(0.05, 0.0), (0.0, 0.0)}
    assert (0.05, 0.0) in wheels


def test_a_pivot_stays_inside_the_set_and_turns_towards_the_waypoint() -> None:
    sep, margin = 0.1397, 0.005
    box = ConvexPolygon.from_vertices([[0.0, 0.0], [0.4, 0.0], [0.4, 0.4], [0.0, 0.4]])
    pose = (0.2, 0.34, math.pi / 2)
    pv = plan_pivot(pose, [box], sep, 0.0, margin)
    assert pv is not None
    assert pv.direction == -1
    assert pv.wheels(0.05) == (0.05, 0.0)
    assert math.radians(10.0) <= pv.angle <= pv.checked - math.radians(10.0) + 1e-9
    for k in range(101):
        c = pivot_centre(pose, sep, pv.direction, pv.checked * k / 100)
        assert box.margin(c) >= margin - 1e-12
    assert box.margin(pivot_centre(pose, sep, -1, pv.checked + math.radians(2.0))) < margin
    cx, cy = pivot_centre((0.0, 0.0, 0.0), sep, 1, math.pi / 2)
    assert math.isclose(cx, sep / 2)
    assert math.isclose(cy, sep / 2)
    assert plan_pivot((0.2, 0.395, math.pi / 2), [box], sep, 0.0, margin) is None
    assert plan_pivot((0.5, 0.5, 0.0), [box], sep, 0.0, margin) is None


def test_bad_rules_are_refused_by_name() -> None:
    for kw in ({"pose_timeout": 0.0}, {"stuck_time": -1.0}, {"jump_slack": math.nan},
               {"brake_after": -0.1}, {"retry_interval": math.inf}):  # fmt: skip
        with pytest.raises(PlanInputError, match=next(iter(kw))):
            FollowerConfig(**kw).validate()  # type: ignore[arg-type]
    with pytest.raises(PlanInputError, match="period"):
        FollowerConfig(rhc=RHCConfig(period=5.0)).validate()


def test_waypoints_the_robot_drove_past_are_skipped_not_aimed_back_at(
    follower: Follower,
) -> None:
    """Closely spaced corner waypoints: a robot past one must not aim back at it (a
    non-reversing robot then crawls forward, away from it, for ever)."""
    planner = follower.planner
    wps = [(0.3, 0.3), (1.0, 0.3), (1.05, 0.31), (1.1, 0.33), (1.75, 1.8)]
    planner.set_plan(L_SETS, wps)
    planner.halt()
    assert planner.waypoint_index == 1
    planner.step(0.0, (1.07, 0.32, 0.0))  # past (1.0, 0.3) and (1.05, 0.31)
    assert planner.waypoint_index == 3
    # Standing on a waypoint does not skip it; nor does a waypoint far ahead get skipped.
    planner.set_plan(L_SETS, wps)
    planner.halt()
    planner.step(0.0, (0.3, 0.3, 0.0))
    assert planner.waypoint_index == 1


def test_a_random_world_with_a_passed_corner_waypoint_reaches_the_goal() -> None:
    """random_world(12, 869404): the robot used to pass a corner waypoint 5 cm from the next
    and crawl along a set's edge past the goal into the field edge (stuck)."""
    from hierplan.sim.lockstep import SimConfig, simulate_world
    from hierplan.sim.worlds import random_world

    run = simulate_world(random_world(12, 869404), SimConfig(seed=869404))
    assert run.outcome == "goal", run.reason
    assert not run.collision


def test_a_pivot_may_pass_from_the_set_holding_the_robot_into_an_overlapping_one() -> None:
    """Every feasible set is in the free C-space, so their union is too: a robot near the edge
    of the set holding it may pivot into the overlapping set."""
    sep = 0.1397
    low = ConvexPolygon.from_vertices([[0.0, 0.0], [1.0, 0.0], [1.0, 0.3], [0.0, 0.3]])
    tall = ConvexPolygon.from_vertices([[0.0, 0.0], [0.5, 0.0], [0.5, 1.0], [0.0, 1.0]])
    pose = (0.3, 0.27, 0.0)  # 3 cm under the low box's top edge, facing +x
    alone = plan_pivot(pose, [low], sep, math.pi / 2)
    both = plan_pivot(pose, [low, tall], sep, math.pi / 2)
    assert both is not None
    assert both.direction == 1
    assert alone is None or alone.checked < both.checked
    for k in range(101):
        c = pivot_centre(pose, sep, both.direction, both.checked * k / 100)
        assert max(low.margin(c), tall.margin(c)) >= 0.005 - 1e-12


def test_plan_and_pose_messages_in_another_frame_or_too_big_are_refused_by_name(
    follower: Follower,
) -> None:
    f = _fresh(follower)
    f.on_plan(L_SETS, L_WAYPOINTS, plan_id=1)
    assert f.screen_plan("map", 2, [4, 4], 3) is None
    assert f.screen_plan("", 2, [4, 4], 3) is None
    out = f.screen_plan("odom", 2, [4, 4], 3)
    assert out is not None
    assert out.status is Status.INVALID_INPUT
    assert "feasible_sets: frame 'odom' is not 'map'; keeping the last valid plan" in out.message
    big = f.screen_plan("map", 1, [10_000], 2)
    assert big is not None
    assert "10000 vertices" in big.message
    assert f.plan_id == 1
    assert f.on_pose((0.3, 0.3, 0.0), 0.0, 0.0, frame="base_link") is False
    assert f.status == (Status.INVALID_INPUT, "robot_pose: frame 'base_link' is not 'map'")
    assert f.tick(0.0).status is Status.NO_POSE  # the refused pose was not taken


def test_at_rest_with_every_solve_failing_it_retries_slowly_until_a_new_plan() -> None:
    """Nose to a set's edge with no room to pivot (min wheel speed > 0: no pivot at all), each
    pose would start a failing solve; after ``stuck_time`` at most one solve per
    ``retry_interval`` runs, the wheels stay stopped, and a new plan is tried within it."""
    sets = [ConvexPolygon.from_vertices([[0.1, 0.1], [2.0, 0.1], [2.0, 0.5], [0.1, 0.5]]),
            L_SETS[1]]  # fmt: skip
    cfg = FollowerConfig(stuck_time=0.5, retry_interval=0.5, min_solve_interval=0.0)
    f = Follower(Robot(min_wheel_speed=0.01), cfg)
    f.on_plan(sets, [(0.3, 0.44), (1.72, 0.32), (1.75, 1.8)], plan_id=1)
    pose = (0.3, 0.44, math.pi / 2)
    solves: list[float] = []
    t = 0.0
    while t < 4.0:
        f.on_pose(pose, t, t)
        out = f.tick(t, Trigger.POSE)
        if out.solved:
            solves.append(t)
            assert out.trajectory is None, "a solve facing the edge succeeded"
        if not f.recovering:
            assert (f.command(t).left, f.command(t).right) == (0.0, 0.0)
        t = round(t + 0.05, 6)
    late = [s for s in solves if s >= 2.5]
    assert late, "no solve after stuck_time"
    assert all(b - a >= 0.5 - 1e-9 for a, b in itertools.pairwise(late)), late
    assert len([s for s in solves if s < 0.5]) >= 5, "solves before stuck_time were skipped"
    # A new plan is tried within the retry interval, not at once: the wheels stay stopped.
    f.on_plan(sets, [(0.3, 0.44), (1.0, 0.3), (1.72, 0.32), (1.75, 1.8)], plan_id=2)
    t0, solved = t, None
    while solved is None and t < t0 + 1.0:
        f.on_pose(pose, t, t)
        if f.tick(t, Trigger.POSE).solved:
            solved = t
        t = round(t + 0.05, 6)
    assert solved is not None, "the new plan was never tried"
    assert solved - late[-1] >= 0.5 - 1e-9


def test_a_late_pose_brakes_along_the_trajectory_and_a_fresh_one_drives_on(
    follower: Follower,
) -> None:
    # Driving on poses at 30 Hz; then the poses stop (a dead camera or localiser). After
    # brake_after the robot brakes along the certified curve at the motors' ramp, at rest long
    # before pose_timeout; a fresh pose then solves and drives on.
    from hierplan.kinematics import Pose2D, step

    # A long pose_timeout: the brake alone must bring the robot to rest (with the defaults
    # pose_timeout, 0.5 s, ends it by halting at about the same time).
    f = _fresh(follower, pose_timeout=1.0)
    f.on_plan(L_SETS, L_WAYPOINTS, plan_id=1)
    pose = Pose2D(0.3, 0.3, 0.0)
    t, last = 0.0, -1.0
    while t < 1.5:
        if t - last >= 1 / 30 - 1e-9:
            last = t
            if f.on_pose((pose.x, pose.y, pose.theta), stamp=t, now=t):
                f.tick(t, Trigger.POSE)
        cmd = f.command(t)
        pose = step(pose, cmd.left, cmd.right, ROBOT.wheel_separation, 0.02)
        t = round(t + 0.02, 6)
    assert f.status[0] is Status.OK
    moving = f.command(t)
    assert moving.left + moving.right > 0.1
    speeds = []
    while t < last + f.config.pose_timeout:
        cmd = f.command(t)
        speeds.append((t - last, cmd.left, cmd.right))
        t = round(t + 0.02, 6)
    at_rest = [dt for dt, ul, ur in speeds if (ul, ur) == (0.0, 0.0)]
    assert at_rest, "never braked to rest before pose_timeout"
    brake_time = ROBOT.max_wheel_speed / ROBOT.max_wheel_acceleration
    assert at_rest[0] <= f.config.brake_after + brake_time + 0.04
    assert f.status[0] is Status.STALE_INPUT
    assert "braking" in f.status[1]
    # Both wheels fell together (the curvature is kept), each by at most one ramp step a tick.
    steps = np.abs(np.diff(np.array([(ul, ur) for _, ul, ur in speeds]), axis=0))
    assert steps.max() <= ROBOT.max_wheel_acceleration * 0.02 * 1.05 + 1e-9
    # A fresh pose drives on.
    assert f.on_pose((pose.x, pose.y, pose.theta), stamp=t, now=t)
    out = f.tick(t, Trigger.POSE)
    assert out.solved
    assert out.status is Status.OK
    later = f.command(t + 0.3)
    assert later.left + later.right > 0.0
