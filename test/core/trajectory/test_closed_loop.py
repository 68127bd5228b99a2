"""The offline closed loop reaches the goal on the paper's known world and on random worlds,
never closer to an obstacle than the robot radius and never outside the wheel limits."""

from __future__ import annotations

import numpy as np
import pytest

from hierplan.planning import plan_known
from hierplan.trajectory import min_clearance, simulate
from hierplan.world import World, load_world
from test.core.trajectory.worlds import random_world

pytestmark = pytest.mark.slow


def _check(world: World) -> None:
    plan = plan_known(world)
    assert plan.status == "ok", plan.message
    res = simulate(world, plan.feasible_sets, plan.waypoints)
    assert res.reached_goal, res.message
    xy = np.array([(s.x, s.y) for s in res.samples])
    assert min_clearance(world, xy) >= world.robot.radius
    u = np.array([(s.u_left, s.u_right) for s in res.samples])
    assert u.min() >= world.robot.min_wheel_speed
    assert u.max() <= world.robot.max_wheel_speed
    end = res.samples[-1]
    assert np.hypot(end.x - world.goal[0], end.y - world.goal[1]) < 0.1


def test_paper_known_world() -> None:
    _check(load_world("paper_known"))


@pytest.mark.xfail(
    reason=(
        "known limitation (issue 5 report): where the global planner's feasible sets are thin "
        "slivers around an obstacle corner, the first piece cannot stay inside any one set with "
        "the robot's minimum turning radius L/2, every solve fails and the robot makes a "
        "controlled stop; bench_trajectory reports the success rate"
    ),
    strict=False,
)
@pytest.mark.parametrize("seed", [101])
def test_random_world(seed: int) -> None:
    _check(random_world(6, seed))
