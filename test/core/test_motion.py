"""Moving obstacles over time: a bouncing constant velocity, a patrol that wraps round its closed
path, timed waypoints that hold their ends, appear_at, and non-convex pieces moving with their
outline (``World.at`` / ``World.obstacles_at``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from hierplan.motion import ConstantVelocity
from hierplan.world import World, WorldError, parse_world, world_to_dict

SQUARE = [[0.4, 0.4], [0.6, 0.4], [0.6, 0.6], [0.4, 0.6]]  # centre (0.5, 0.5), 0.2 m wide


def world(*obstacles: Any) -> World:
    return parse_world(
        {"field": [3.0, 2.0], "start": [0.2, 1.8], "goal": [2.8, 1.8], "obstacles": list(obstacles)}
    )


def low_corner(w: World, t: float, oid: int = 0) -> list[float]:
    polys = dict(w.obstacles_at(t))
    return polys[oid].vertices.min(axis=0).round(9).tolist()


def test_a_constant_velocity_moves_linearly_and_bounces_off_the_field_edge() -> None:
    w = world({"outline": SQUARE, "motion": {"velocity": [0.5, 0.0]}})
    assert low_corner(w, 0.0) == [0.4, 0.4]
    assert low_corner(w, 2.0) == [1.4, 0.4]
    # The square's right side reaches x = 3 at t = (3 - 0.6) / 0.5 = 4.8 s, then comes back.
    assert low_corner(w, 4.8) == pytest.approx([2.8, 0.4])
    assert low_corner(w, 5.8) == pytest.approx([2.3, 0.4])
    # ... to the left edge (x = 0 at t = 4.8 + 2.8 / 0.5 = 10.4 s) and forward again.
    assert low_corner(w, 10.4) == pytest.approx([0.0, 0.4])
    assert low_corner(w, 11.4) == pytest.approx([0.5, 0.4])


def test_a_patrol_follows_its_closed_path_and_wraps_round_to_the_start() -> None:
    path = [[0.5, 0.5], [1.5, 0.5], [1.5, 1.0]]  # lap: 1 + 0.5 + hypot(1, 0.5) = 2.618 m
    w = world({"outline": SQUARE, "motion": {"patrol": {"path": path, "speed": 0.25}}})
    lap = 1.5 + float(np.hypot(1.0, 0.5))
    assert low_corner(w, 0.0) == [0.4, 0.4]
    assert low_corner(w, 2.0) == pytest.approx([0.9, 0.4])  # half-way along the first leg
    assert low_corner(w, 5.0) == pytest.approx([1.4, 0.65])  # half-way up the second
    f = 0.5  # half-way back along the closing segment
    back = (1.0 + 0.5 + f * (lap - 1.5)) / 0.25
    assert low_corner(w, back) == pytest.approx([1.4 - f, 0.9 - 0.5 * f])
    for k in (1, 2, 7):
        assert low_corner(w, k * lap / 0.25) == pytest.approx([0.4, 0.4])  # round again
        assert low_corner(w, k * lap / 0.25 + 2.0) == pytest.approx([0.9, 0.4])


def test_timed_waypoints_are_linear_between_and_hold_the_first_and_last_positions() -> None:
    wps = [[1.0, 0.5, 0.5], [3.0, 1.5, 0.5], [4.0, 1.5, 1.5]]
    w = world({"outline": SQUARE, "motion": {"waypoints": wps}})
    assert low_corner(w, 0.0) == [0.4, 0.4]  # before the first time: the first position
    assert low_corner(w, 1.0) == [0.4, 0.4]
    assert low_corner(w, 2.0) == pytest.approx([0.9, 0.4])
    assert low_corner(w, 3.5) == pytest.approx([1.4, 0.9])
    for t in (4.0, 5.0, 1e6):
        assert low_corner(w, t) == pytest.approx([1.4, 1.4])  # holds the last


def test_an_obstacle_is_absent_before_appear_at_and_its_motion_starts_then() -> None:
    w = world(
        SQUARE,
        {"outline": [[2.0, 0.2], [2.2, 0.2], [2.2, 0.4]], "appear_at": 3.0},
        {"outline": [[1.0, 1.0], [1.2, 1.0], [1.2, 1.2]], "motion": {"velocity": [0.1, 0.0]},
         "appear_at": 2.0},
    )  # fmt: skip
    assert [i for i, _ in w.obstacles_at(0.0)] == [0]
    assert [i for i, _ in w.obstacles_at(2.5)] == [0, 2]
    assert [i for i, _ in w.obstacles_at(3.0)] == [0, 1, 2]
    assert low_corner(w, 2.0, 2) == [1.0, 1.0]  # where written, when it appears
    assert low_corner(w, 4.0, 2) == pytest.approx([1.2, 1.0])
    assert low_corner(w, 4.0, 1) == [2.0, 0.2]
    snap = w.at(2.5)
    assert snap.obstacle_ids == (0, 2)
    assert not snap.motions
    assert snap.obstacles[0] is w.obstacles[0]  # a static obstacle keeps its polygon


def test_the_convex_pieces_of_a_moving_non_convex_obstacle_move_with_its_outline() -> None:
    u = [[1.0, 0.5], [1.6, 0.5], [1.6, 1.1], [1.45, 1.1], [1.45, 0.65], [1.15, 0.65],
         [1.15, 1.1], [1.0, 1.1]]  # fmt: skip
    w = world({"outline": u, "motion": {"velocity": [0.1, 0.2]}})
    snap = w.at(2.0)
    (moved,) = snap.outlines
    assert len(moved.pieces) == 3
    assert snap.obstacle_ids == (0, 0, 0)
    assert snap.obstacles == moved.pieces
    d = np.array([0.2, 0.4])
    for a, b in zip(w.outlines[0].pieces, moved.pieces, strict=True):
        assert b.vertices == pytest.approx(a.vertices + d)
        assert b.contains(a.centroid + d)
        assert b.margin(a.vertices[0] + d) == pytest.approx(0.0, abs=1e-12)
    assert not moved.contains(np.array([1.3, 0.9]) + d)  # the notch moved too: floor
    assert moved.contains(np.array([1.05, 0.9]) + d)


def test_a_world_without_motion_is_as_before_and_at_any_time_is_itself() -> None:
    w = world(SQUARE, {"outline": [[2.0, 0.2], [2.2, 0.2], [2.2, 0.4]]})
    assert w.motions == ()
    assert w.at(12.5) is w
    assert world_to_dict(w)["obstacles"] == [SQUARE, [[2.0, 0.2], [2.2, 0.2], [2.2, 0.4]]]


def test_motions_round_trip_through_world_to_dict() -> None:
    w = world(
        SQUARE,
        {"outline": [[1.0, 1.0], [1.2, 1.0], [1.2, 1.2]], "motion": {"velocity": [0.1, -0.05]}},
        {"outline": [[2.0, 0.2], [2.2, 0.2], [2.2, 0.4]], "appear_at": 3.0,
         "motion": {"patrol": {"path": [[2.1, 0.3], [2.1, 1.3]], "speed": 0.2}}},
        {"outline": [[2.5, 1.0], [2.7, 1.0], [2.7, 1.2]],
         "motion": {"waypoints": [[0.0, 2.6, 1.1], [5.0, 2.6, 0.3]]}},
    )  # fmt: skip
    d = world_to_dict(w)
    assert d["obstacles"][0] == SQUARE
    again = parse_world(d)
    assert again.motions == w.motions
    for t in (0.0, 1.7, 4.2, 33.0):
        for (i, a), (j, b) in zip(w.obstacles_at(t), again.obstacles_at(t), strict=True):
            assert i == j
            assert a.vertices == pytest.approx(b.vertices)


def test_the_start_is_checked_against_moving_obstacles_where_they_are_at_t0() -> None:
    w = world({"outline": [[0.1, 1.7], [0.3, 1.7], [0.3, 1.9], [0.1, 1.9]], "appear_at": 1.0})
    assert w.collisions() == []  # not there yet
    w = world({"outline": [[0.1, 1.6], [0.3, 1.6], [0.3, 1.9], [0.1, 1.9]],
               "motion": {"velocity": [0.1, 0.0]}})  # fmt: skip
    assert "start" in w.collisions()[0]
    w = world({"outline": [[2.7, 1.7], [2.9, 1.7], [2.9, 1.9], [2.7, 1.9]], "appear_at": 9.0})
    assert "goal" in w.collisions()[0]  # dropped on the goal for good


def test_a_time_that_is_not_finite_is_refused() -> None:
    w = world({"outline": SQUARE, "motion": {"velocity": [0.1, 0.0]}})
    with pytest.raises(WorldError, match="time: must be finite"):
        w.at(float("nan"))


def test_a_constant_velocity_without_walls_drifts_and_one_wall_reflects() -> None:
    assert ConstantVelocity((0.1, -0.2)).offset(10.0) == pytest.approx((1.0, -2.0))
    one = ConstantVelocity((0.1, 0.0), high=(0.5, math.inf))
    assert one.offset(4.0) == pytest.approx((0.4, 0.0))
    assert one.offset(7.0) == pytest.approx((0.3, 0.0))  # 0.2 m back from the wall at 0.5
