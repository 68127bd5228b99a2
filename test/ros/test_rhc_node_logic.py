"""rhc_planner's end-of-trajectory guard, in process (a real node object and a real
RecedingHorizonPlanner, no DDS traffic): when no newer trajectory replaces the followed one, the
commands slow down along the curve and are zero from its end on, where the planner alone would
keep the end's wheel speeds (and drive out of its feasible sets, as seen on a loaded machine
whose solves took longer than the rest of the trajectory)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest

from test.core.trajectory.worlds import L_SETS, L_WAYPOINTS

pytestmark = pytest.mark.ros


@pytest.fixture
def node() -> Iterator[Any]:
    """The node on rclpy's default context (the probes of the other tests use their own)."""
    import rclpy
    from hierplan_mid.rhc_planner import RhcPlannerNode

    rclpy.init(args=["rhc_guard_test"])
    n = RhcPlannerNode()
    yield n
    n.destroy_node()
    rclpy.try_shutdown()


def test_commands_stop_on_the_curve_at_the_end_of_the_followed_trajectory(node: Any) -> None:
    from hierplan.trajectory import PlannerState

    planner = node._make_planner()
    planner.set_plan(L_SETS, L_WAYPOINTS)
    rep = planner.step(0.0, (0.3, 0.3, 0.0))
    assert rep.state is PlannerState.OK
    traj = planner.trajectory
    end = traj.end_time
    ts = planner.config.stop_time
    # Well before the end both agree.
    assert node._end_guard(planner, 1.0) == planner.command(1.0)
    # Past the end the planner alone keeps driving; the guard has stopped.
    assert max(planner.command(end + 1.0)) > 0.0
    times = [end - 0.6 + 0.02 * k for k in range(80)]
    cmds = [node._end_guard(planner, t) for t in times]
    speeds = [0.5 * (left + right) for left, right in cmds]
    started = next(i for i, t in enumerate(times) if t >= end - 0.5 * ts - 0.021)
    assert all(b <= a + 1e-9 for a, b in zip(speeds[started:], speeds[started + 1 :], strict=False))
    assert all(c == (0.0, 0.0) for c, t in zip(cmds, times, strict=True) if t >= end + ts)
    # It stops on the certified curve: the distance covered from the start of the stop is at
    # most what is left of the curve.
    import numpy as np

    dt = 0.02
    driven = sum(dt * v for v in speeds[started:])
    tau0 = times[started] - traj.start_time
    taus = np.linspace(tau0, traj.basis.horizon, 400)
    rest = float(np.trapezoid([np.hypot(*traj.local(float(u), 1)) for u in taus], taus))
    assert driven <= rest + 0.004, f"drove {driven:.4f} m, only {rest:.4f} m of curve left"
    for left, right in cmds:
        assert 0.0 <= left <= planner.robot.max_wheel_speed + 1e-12
        assert 0.0 <= right <= planner.robot.max_wheel_speed + 1e-12
    # A new trajectory ends the guard's stop.
    rep = planner.step(end - 0.3, (1.0, 0.3, 0.0))
    assert rep.state in (PlannerState.OK, PlannerState.STOPPING, PlannerState.FALLBACK)
    if rep.state is PlannerState.OK:
        t = end - 0.2
        assert node._end_guard(planner, t) == planner.command(t)
        assert not math.isclose(sum(planner.command(t)), 0.0)


def test_grid_waypoints_collapse_and_the_first_target_is_ahead() -> None:
    from hierplan_mid.rhc_planner import condition_waypoints

    # Cell centres of a grid path: a straight run, a diagonal run, a straight run.
    cells = [(0.05 * i, 0.0) for i in range(6)]
    cells += [(0.25 + 0.05 * i, 0.05 * i) for i in range(1, 5)]
    cells += [(0.45 + 0.05 * i, 0.2) for i in range(1, 6)]
    out = condition_waypoints(cells, tolerance=0.01, lookahead=0.0)
    assert out == [(0.0, 0.0), (0.25, 0.0), (0.45, 0.2), (0.7, 0.2)]
    ahead = condition_waypoints(cells, tolerance=0.01, lookahead=0.3)
    assert ahead == [(0.0, 0.0), (0.45, 0.2), (0.7, 0.2)]
    # The goal is never dropped, nor the start; nothing changes with both at 0.
    assert condition_waypoints(cells, 0.01, 10.0) == [(0.0, 0.0), (0.7, 0.2)]
    assert condition_waypoints(cells, 0.0, 0.0) == cells
    # A funnel path's corners (far off the chords) survive the tolerance.
    corners = [(0.25, 0.25), (1.0, 0.9), (2.0, 1.0), (3.4, 2.19)]
    assert condition_waypoints(corners, 0.03, 0.0) == corners


def test_an_error_in_the_solver_thread_stops_the_wheels_and_fails_the_spin(node: Any) -> None:
    """The solves run in the node's own thread: a bug there must not leave the robot driving
    on its last command with nobody noticing. The wheels get a stop, the status says so, and
    the error comes out of the executor's spin (the process would end as from a callback)."""
    import time

    from rclpy.executors import SingleThreadedExecutor

    from hierplan_msgs.msg import PlannerStatus

    def broken() -> None:
        raise RuntimeError("boom")

    node._last_wheels = (0.1, 0.1)
    node._on_wake = broken
    node._wake("pose")
    node._solver.join(timeout=10.0)
    assert not node._solver.is_alive()
    assert node._last_wheels == (0.0, 0.0)
    assert node.status._last[0] == PlannerStatus.SOLVER_FAILED
    assert "boom" in node.status._last[1]
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    deadline = time.monotonic() + 10.0

    def spin_for_ten_seconds() -> None:
        while time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)

    with pytest.raises(RuntimeError, match="boom"):
        spin_for_ten_seconds()
    ex.remove_node(node)
