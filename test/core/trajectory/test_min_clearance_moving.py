"""min_clearance with sample times measures each point against the obstacles where they are at
its time, so a moving obstacle's pass counts and its position as written alone does not."""

from __future__ import annotations

import pytest

from hierplan.trajectory import min_clearance
from hierplan.world import parse_world


def test_each_point_is_measured_against_the_field_at_its_time() -> None:
    world = parse_world(
        {"field": [2.0, 1.0], "start": [0.2, 0.5], "goal": [1.8, 0.5],
         "obstacles": [{"outline": [[0.9, 0.0], [1.1, 0.0], [1.1, 0.2], [0.9, 0.2]],
                        "motion": {"velocity": [0.0, 0.1]}}]}
    )  # fmt: skip
    pts = [(1.0, 0.5), (1.0, 0.5)]
    assert min_clearance(world, pts) == pytest.approx(0.3)  # as written
    assert min_clearance(world, pts, times=[0.0, 2.0]) == pytest.approx(0.1)  # y 0.2-0.4 at 2 s
    assert min_clearance(world, pts, times=[0.0, 4.0]) == pytest.approx(-0.1)  # inside at 4 s
