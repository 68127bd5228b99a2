"""The lockstep simulator runs moving obstacles on simulated time: a slow obstacle crossing
toward the robot's lane but turning back short of it leaves the run to the goal, clear of it at
every sample where it was then; and one driven into a robot that stands still (its goal walled
off) ends the run as a collision naming that obstacle. The bundled moving_field is driven to
its goal."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hierplan.sim.lockstep import SimConfig, simulate_world
from hierplan.world import World, load_world, parse_world

ROBOT = {"radius": 0.09, "wheel_radius": 0.0254, "wheel_separation": 0.1397,
         "max_wheel_speed": 0.1524, "min_wheel_speed": 0.0}  # fmt: skip


def crossing() -> World:
    """A 2 m x 1.2 m field, the robot's lane along y = 0.3 and a 0.15 m block shuttling across
    it from y 1.0 down to y 0.7 (its lowest edge 0.625 m) and back at 3 cm/s."""
    block = [[0.9, 0.925], [1.05, 0.925], [1.05, 1.075], [0.9, 1.075]]
    return parse_world(
        {"name": "crossing", "field": [2.0, 1.2], "robot": ROBOT, "start": [0.3, 0.3, 0.0],
         "goal": [1.7, 0.3],
         "obstacles": [{"outline": block,
                        "motion": {"patrol": {"path": [[0.975, 1.0], [0.975, 0.7]],
                                              "speed": 0.03}}}]}
    )  # fmt: skip


@pytest.mark.parametrize("camera", [False, True], ids=["ground-truth-noise", "camera"])
def test_a_slow_crossing_obstacle_that_stops_short_of_the_lane_leaves_the_goal_reachable(
    camera: bool,
) -> None:
    world = crossing()
    run = simulate_world(world, SimConfig(seed=2, camera=camera))
    assert run.outcome == "goal", run.reason
    assert not run.collision
    last = run.samples[-1]
    assert math.dist((last.x, last.y), world.goal) <= 0.05 + 1e-3
    # Every sample against the block where it was at that sample's time.
    r = world.robot.radius
    gaps = [-float(dict(world.obstacles_at(s.t))[0].margin((s.x, s.y))) - r for s in run.samples]
    assert min(gaps) > 0.1
    assert 0.0 < run.min_clearance <= min(gaps) + 1e-9  # the simulator's measure adds the edge


def test_an_obstacle_driven_into_a_robot_standing_still_is_a_collision_naming_it() -> None:
    # A wall across the whole field cuts the goal off: the global planner finds no path and the
    # robot stands at its start; a block 0.21 m to its left closes in at 0.1 m/s.
    wall = [[1.4, 0.0], [1.5, 0.0], [1.5, 1.2], [1.4, 1.2]]
    block = [[0.1, 0.5], [0.3, 0.5], [0.3, 0.7], [0.1, 0.7]]
    world = parse_world(
        {"name": "rammed", "field": [2.0, 1.2], "robot": ROBOT, "start": [0.6, 0.6, 0.0],
         "goal": [1.75, 0.6],
         "obstacles": [wall, {"outline": block, "motion": {"velocity": [0.1, 0.0]}}]}
    )  # fmt: skip
    assert world.collisions() == []
    run = simulate_world(world, SimConfig(seed=0, pose_noise=(0.0, 0.0)))
    assert run.outcome == "collision", run.reason
    assert run.collision
    assert "touches moving obstacle 1 at t = " in run.reason
    contact = (0.6 - world.robot.radius - 0.3) / 0.1  # 2.1 s
    assert run.sim_time == pytest.approx(contact, abs=0.02)
    xy = np.array([(s.x, s.y) for s in run.samples])
    assert np.abs(xy - [0.6, 0.6]).max() < 1e-9  # it never moved
    # The robot's last clear pose, within one physics step of the block's travel (1 mm).
    assert run.min_clearance < 0.002


def test_the_bundled_moving_field_reaches_the_goal_clear_of_every_obstacle_at_every_sample() -> (
    None
):
    world = load_world("moving_field")
    assert world.moving_ids
    assert any(m.appear_at > 0 for m in world.motions)
    run = simulate_world(world, SimConfig(seed=1))
    assert run.outcome == "goal", run.reason
    assert run.min_clearance > 0.0  # measured at each sample's time
