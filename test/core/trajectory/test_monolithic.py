"""The monolithic baseline OCP: solves a small world safely; fails cleanly when it cannot."""

from __future__ import annotations

import numpy as np
import pytest

from hierplan.trajectory import MonolithicOCP, PlanInputError, rollout_guess
from test.core.trajectory.worlds import l_world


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
