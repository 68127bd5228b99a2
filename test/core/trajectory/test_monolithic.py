"""The monolithic baseline OCP: solves a small world safely; fails cleanly when it cannot."""

from __future__ import annotations

import numpy as np
import pytest

from hierplan.trajectory import (
    InitialState,
    MonolithicOCP,
    PlanInputError,
    PlannerState,
    rollout_guess,
    simulate,
)
from hierplan.trajectory.monolithic import MonolithicPlanner, obstacle_clearance
from test.core.trajectory.worlds import L_SETS, L_WAYPOINTS, l_world


def test_monolithic_solution_keeps_the_radius_from_every_obstacle() -> None:
    w = l_world(0.0)
    mono = MonolithicOCP(w)
    g = rollout_guess(mono.basis, w.robot, w.start, [(1.7, 0.32)])
    res = mono.solve(w.start, (1.7, 0.32), g)
    assert res.ok, res.status
    assert res.trajectory is not None
    assert res.min_clearance >= w.robot.radius - 1e-6
    xy = res.trajectory.local(np.linspace(0, mono.basis.horizon, 300))
    for poly in w.obstacles:
        assert min(-poly.margin(p) for p in xy) >= w.robot.radius - 1e-6
    assert res.trajectory.local(mono.basis.horizon)[0] > 0.6  # made progress


def test_start_inside_an_obstacle_margin_fails_without_raising() -> None:
    w = l_world(0.0)
    mono = MonolithicOCP(w)
    pose = (0.3, 0.58, 0.0)  # 4 cm from the obstacle above: closer than the radius
    g = rollout_guess(mono.basis, w.robot, pose, [(1.7, 0.32)])
    res = mono.solve(pose, (1.7, 0.32), g)
    assert not res.ok


def test_nan_pose_raises() -> None:
    w = l_world(0.0)
    mono = MonolithicOCP(w)
    g = np.zeros((mono.basis.n_control, 2))
    with pytest.raises(PlanInputError, match="finite"):
        mono.solve((float("nan"), 0.3, 0.0), (1, 1), g)


def test_obstacle_clearance_matches_the_polygon_margin() -> None:
    w = l_world(0.0)
    rng = np.random.default_rng(3)
    pts = rng.uniform([0.0, 0.0], [w.width, w.height], size=(200, 2))
    want = min(-poly.margin(p) for p in pts for poly in w.obstacles)
    assert obstacle_clearance(w, pts) == pytest.approx(want, abs=1e-12)
    inside = np.array([[0.5, 1.0]])  # inside the first obstacle
    assert obstacle_clearance(w, inside) < 0


def test_unknown_solver_raises() -> None:
    with pytest.raises(PlanInputError, match="solver"):
        MonolithicOCP(l_world(0.0), solver="snopt")


def test_sqp_backend_solves_the_small_world_safely() -> None:
    w = l_world(0.0)
    mono = MonolithicOCP(w, solver="sqpmethod")
    g = rollout_guess(mono.basis, w.robot, w.start, [(1.7, 0.32)])
    res = mono.solve(w.start, (1.7, 0.32), g)
    assert res.ok, res.status
    assert res.min_clearance >= w.robot.radius - 1e-6


def test_start_a_hair_inside_the_radius_is_solved_but_not_one_well_inside() -> None:
    w = l_world(0.0)
    mono = MonolithicOCP(w)
    top = 0.62  # lower edge of the obstacle above the corridor
    for gap, ok in ((w.robot.radius - 1e-3, True), (w.robot.radius - 0.02, False)):
        pose = (0.5, top - gap, -0.3)  # heading away from the obstacle
        g = rollout_guess(mono.basis, w.robot, pose, [(1.7, 0.32)])
        res = mono.solve(pose, (1.7, 0.32), g)
        assert res.ok is ok, (gap, res.status)


def test_warm_started_monolithic_loop_reaches_the_goal_with_certified_steps() -> None:
    w = l_world(0.0)
    for multipliers in (True, False):
        planner = MonolithicPlanner(w, multipliers=multipliers)
        res = simulate(w, L_SETS, L_WAYPOINTS, planner=planner)
        assert res.reached_goal, res.message
        assert res.failures == 0
        solved = [r for r in res.reports if r.solve_ms > 0]
        assert len(solved) > 20
        assert all(r.state is PlannerState.OK and r.trajectory is not None for r in solved)
        xy = np.array([(s.x, s.y) for s in res.samples])
        assert obstacle_clearance(w, xy) >= w.robot.radius - 2e-3
        lo, hi = w.robot.min_wheel_speed, w.robot.max_wheel_speed
        assert all(lo <= s.u_left <= hi and lo <= s.u_right <= hi for s in res.samples)
        # Warm steps start from the previous plan's separating lines (kept after each solve).
        assert planner.monolithic._last is not None


def test_repeated_failed_problem_is_not_solved_twice() -> None:
    w = l_world(0.0)
    planner = MonolithicPlanner(w)
    pose = (0.3, 0.58, 0.0)  # inside the radius of the obstacle above: infeasible
    g = rollout_guess(planner.basis, w.robot, pose, [(1.7, 0.32)])
    state = InitialState(*pose)
    first = planner.ocp.solve(state, (1.7, 0.32), L_SETS[:1] * 8, g)
    again = planner.ocp.solve(state, (1.7, 0.32), L_SETS[1:] * 8, g)  # other sets, same problem
    assert not first.ok
    assert not again.ok
    assert first.cpu_ms > 0
    assert again.cpu_ms == 0.0
    assert again.status == first.status


def test_separation_proof_accepts_the_solution_rejects_a_piece_in_an_obstacle() -> None:
    w = l_world(0.0)
    mono = MonolithicOCP(w)
    g = rollout_guess(mono.basis, w.robot, w.start, [(1.7, 0.32)])
    assert mono.solve(w.start, (1.7, 0.32), g).ok
    assert mono._last is not None
    traj, lines = mono._last
    st = mono.structure(0.0)
    r0 = np.full(len(w.obstacles), w.robot.radius)
    cp = traj.control_points.copy()
    assert mono._check_lines(st, cp, lines, r0) == ""
    cp[5] = (0.7, 0.58)  # 4 cm below the obstacle above the corridor
    assert "not separated from obstacle 0" in mono._check_lines(st, cp, lines, r0)
