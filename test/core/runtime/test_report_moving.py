"""The demo summary's clearance counts a moving obstacle where it was at each ground-truth pose's
world time (its stamp less the recorded world_epoch), not where the world file writes it."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from hierplan.bag import BagWriter
from hierplan.runtime.report import load_run, summarise
from hierplan.world import parse_world
from test.core.runtime.test_report import T, pose, write

EPOCH = 1000.0  # the stamp of world time 0


def test_the_clearance_is_measured_against_the_obstacle_where_it_was_at_each_pose(
    tmp_path: Path,
) -> None:
    # A block moving up at 0.1 m/s under a robot standing at (1.0, 0.8): written at y 0-0.2, at
    # world time 4 s at y 0.4-0.6, 0.2 m below the robot's centre.
    world = parse_world(
        {"field": [2.0, 1.5], "start": [1.0, 0.8, 0.0], "goal": [1.8, 1.3],
         "obstacles": [{"outline": [[0.9, 0.0], [1.1, 0.0], [1.1, 0.2], [0.9, 0.2]],
                        "motion": {"velocity": [0.0, 0.1]}}]}
    )  # fmt: skip
    with BagWriter(tmp_path / "bag") as w:
        sec = math.floor(EPOCH)
        epoch = T()["builtin_interfaces/msg/Time"](sec=sec, nanosec=0)
        write(w, "/world_epoch", "builtin_interfaces/msg/Time", EPOCH, epoch)
        for i in range(5):
            t = EPOCH + i
            write(w, "/ground_truth_pose", "geometry_msgs/msg/PoseStamped", t, pose(t, 1.0, 0.8))
    run = load_run(tmp_path / "bag")
    assert run.world_epoch == EPOCH
    r = world.robot.radius
    assert summarise(run, world)["min_clearance_m"] == pytest.approx(0.2 - r)
    run.world_epoch = None  # an older bag: the obstacles as written
    assert summarise(run, world)["min_clearance_m"] == pytest.approx(0.6 - r)
