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


# Random 6-obstacle worlds at the paper's density. With Algorithm A's triangle sets none of the
# first three reached the goal (the sets in the passages between grown obstacles were thin
# strips across the path). 107 has a segment grazing an obstacle (split there), 110 a start
# close to the first segment's set boundary (the set around the start), 113 an S-bend between
# two obstacles (a thin strip, split in halves).
@pytest.mark.parametrize("seed", [100, 101, 102, 107, 110, 113])
def test_random_world(seed: int) -> None:
    _check(random_world(6, seed))
