"""The emulator's physics with moving obstacles: contact is tested against the obstacles where
they are at the model's time, so one that runs into a standing robot is a collision naming it,
and one that has not appeared yet or has moved away is not."""

from __future__ import annotations

from typing import Any

import pytest

from hierplan.terk import DriveConfig, QwerkModel, disc_collision, speed_command
from hierplan.world import World, parse_world

CFG = DriveConfig()


def field(*obstacles: Any) -> World:
    return parse_world(
        {"field": [2.0, 1.5], "start": [1.0, 0.75, 0.0], "goal": [1.8, 1.3],
         "obstacles": list(obstacles)}
    )  # fmt: skip


def test_an_obstacle_running_into_a_standing_robot_is_a_collision_naming_it() -> None:
    # A 0.2 m block 0.3 m left of the robot's disc, closing at 0.2 m/s: contact at t = 1.5 s.
    block = [[0.41, 0.65], [0.61, 0.65], [0.61, 0.85], [0.41, 0.85]]
    world = field({"outline": block, "motion": {"velocity": [0.2, 0.0]}})
    gap = 1.0 - world.robot.radius - 0.61
    m = QwerkModel(world, CFG)
    steps = [m.advance(0.01) for _ in range(300)]
    hits = [k for k, s in enumerate(steps) if s.collision is not None]
    assert hits
    first = steps[hits[0]]
    assert (hits[0] + 1) * 0.01 == pytest.approx(gap / 0.2, abs=0.011)
    assert first.collision is not None
    assert "touches moving obstacle 0 at t = " in first.collision
    assert (first.pose.x, first.pose.y) == (1.0, 0.75)  # it stood still all along
    assert all(s.collision is not None for s in steps[hits[0] :])  # reported while they touch


def test_a_standing_robot_is_clear_of_an_obstacle_before_it_appears_and_hit_when_it_does() -> None:
    block = [[0.95, 0.5], [1.05, 0.5], [1.05, 0.7], [0.95, 0.7]]  # 0.05 m below the centre
    world = field({"outline": block, "appear_at": 0.5})
    assert disc_collision(world, 1.0, 0.75, t=0.49) is None
    hit = disc_collision(world, 1.0, 0.75, t=0.5)
    assert hit is not None
    assert "touches obstacle 0" in hit  # dropped in, not moving
    m = QwerkModel(world, CFG)
    steps = [m.advance(0.01) for _ in range(60)]
    # At t = 0.50 s: step 49 or 50 as the summed step times round.
    assert [s.collision is None for s in steps].index(False) in (49, 50)


def test_a_robot_driving_where_an_obstacle_was_is_clear_once_it_has_moved_away() -> None:
    block = [[1.2, 0.65], [1.4, 0.65], [1.4, 0.85], [1.2, 0.85]]  # in the robot's way at t = 0
    world = field({"outline": block, "motion": {"waypoints": [[0.0, 1.3, 0.75], [1.0, 1.3, 1.3]]}})
    assert disc_collision(world, 1.3, 0.75, t=0.0) is not None
    assert disc_collision(world, 1.3, 0.75, t=1.0) is None
    m = QwerkModel(world, CFG)
    for _ in range(100):  # wait for it to leave
        assert m.advance(0.01).collision is None
    m.apply(speed_command(CFG, 0.15, 0.15))
    steps = [m.advance(0.01) for _ in range(300)]
    assert all(s.collision is None for s in steps)
    assert m.pose.x > 1.35  # through where the block stood
