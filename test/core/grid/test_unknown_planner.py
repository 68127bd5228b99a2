"""The "unknown" global planner: registry, sensing only the horizon, sets in the sensed region."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from hierplan.geometry import ConvexPolygon
from hierplan.grid import UnknownPlanner
from hierplan.planning import PlanningError, PlanRequest, available_planners, make_planner
from hierplan.world import load_world


def _request(world, start, goal=None, obstacles=None) -> PlanRequest:  # type: ignore[no-untyped-def]
    return PlanRequest(
        field_size=world.field_size,
        robot=world.robot,
        obstacles=world.obstacles if obstacles is None else obstacles,
        start=start,
        goal=world.goal if goal is None else goal,
    )


def _check_sets(plan, world, horizon_m: float) -> None:  # type: ignore[no-untyped-def]
    r = world.robot.radius
    start = plan.waypoints[0]
    line = shapely.LineString(plan.waypoints) if len(plan.waypoints) > 1 else shapely.Point(start)
    union = shapely.union_all([shapely.Polygon(s.vertices) for s in plan.feasible_sets])
    assert union.buffer(1e-6).covers(line), "the sets do not cover the waypoint polyline"
    sensed = shapely.box(*(start - horizon_m), *(start + horizon_m))
    for s in plan.feasible_sets:
        poly = shapely.Polygon(s.vertices)
        assert sensed.buffer(1e-9).covers(poly), "a feasible set reaches beyond the horizon"
        for ob in world.obstacles:
            # Clear of every obstacle by the robot radius, up to the polygonal growth tolerance.
            assert poly.distance(shapely.Polygon(ob.vertices)) >= r - 2e-3
    for a, b in zip(plan.feasible_sets, plan.feasible_sets[1:], strict=False):
        assert shapely.Polygon(a.vertices).intersection(shapely.Polygon(b.vertices)).area > 0


def test_registered() -> None:
    assert "unknown" in available_planners()
    p = make_planner("unknown", sensor_horizon=5, grid_resolution=0.1, connectivity=4,
                     algorithm="lpastar")  # fmt: skip
    assert isinstance(p, UnknownPlanner)
    assert p.name == "unknown/lpastar"


@pytest.mark.parametrize(
    ("config", "match"),
    [
        ({"sensor_horizon": 0}, "sensor_horizon must be >= 1"),
        ({"grid_resolution": -0.1}, "grid_resolution must be a positive"),
        ({"connectivity": 6}, "connectivity must be 4 or 8"),
        ({"algorithm": "rrt"}, "unknown algorithm"),
        ({"horizon": 3}, "unexpected keyword"),
    ],
)
def test_bad_config(config: dict[str, object], match: str) -> None:
    with pytest.raises(PlanningError, match=match):
        make_planner("unknown", **config)


@pytest.mark.parametrize("algorithm", ["dstar-lite", "lpastar", "astar"])
def test_drives_to_the_goal_on_sensed_sets(algorithm: str) -> None:
    world = load_world("paper_unknown")
    planner = make_planner("unknown", sensor_horizon=10, grid_resolution=0.05, algorithm=algorithm)
    horizon_m = (10 + 1) * 0.05 * np.sqrt(2)  # the square around the robot's cell, generously
    pose = world.start
    for _ in range(200):
        plan = planner.plan(_request(world, pose))
        assert plan.status == "ok", plan.message
        _check_sets(plan, world, horizon_m)
        if len(plan.waypoints) == 2 and np.allclose(plan.waypoints[-1], world.goal):
            break
        nxt = plan.waypoints[1]
        pose = (float(nxt[0]), float(nxt[1]), 0.0)
    else:
        pytest.fail("did not reach the goal in 200 plans")
    assert isinstance(planner, UnknownPlanner)
    assert planner.learned is not None
    assert planner.searches > 1  # it replanned as obstacles came into view
    assert not planner.learned.known.all()  # and never saw the whole field


def test_only_the_horizon_is_used() -> None:
    world = load_world("paper_unknown")
    planner = UnknownPlanner(sensor_horizon=3, grid_resolution=0.05)
    plan = planner.plan(_request(world, world.start))
    assert plan.status == "ok"
    assert planner.learned is not None
    # Known cells are exactly the 7 x 7 square around the start cell (4, 4).
    known = np.argwhere(planner.learned.known)
    assert known[:, 1].min() == 1
    assert known[:, 1].max() == 7
    assert known[:, 0].min() == 1
    assert known[:, 0].max() == 7
    # The plan goes straight at the goal (nothing seen in the way yet), cut at the horizon.
    assert plan.waypoints[-1][0] <= (7 + 1) * 0.05 + 1e-9
    assert not planner.needs_replan(_request(world, world.start))
    assert planner.needs_replan(_request(world, (0.3, 0.2, 0.0)))


def test_unreachable_goal() -> None:
    world = load_world("paper_unknown")
    # A closed box around the goal.
    gx, gy = world.goal
    box = [
        ConvexPolygon.from_vertices([[gx - 0.3, gy - 0.3], [gx + 0.15, gy - 0.3],
                                     [gx + 0.15, gy - 0.25], [gx - 0.3, gy - 0.25]]),
        ConvexPolygon.from_vertices([[gx - 0.3, gy - 0.3], [gx - 0.25, gy - 0.3],
                                     [gx - 0.25, gy + 0.15], [gx - 0.3, gy + 0.15]]),
    ]  # fmt: skip
    # With the field edge the two walls close the goal off. Sensed from (1.9, 1.9) with a
    # horizon of 12 cells the whole corner is seen (with 10, the unseen last column would
    # still be assumed free and the plan would be "ok").
    planner = UnknownPlanner(sensor_horizon=12, grid_resolution=0.05)
    req = _request(world, (1.9, 1.9, 0.0), obstacles=box)
    plan = planner.plan(req)
    assert plan.status == "unreachable"
    assert "no path" in plan.message


def test_invalid_requests() -> None:
    world = load_world("paper_unknown")
    planner = UnknownPlanner()
    ob = world.obstacles[0]
    inside = tuple(ob.centroid)
    plan = planner.plan(_request(world, (inside[0], inside[1], 0.0)))
    assert plan.status == "invalid_world"
    assert "start" in plan.message
    plan = planner.plan(_request(world, (float("nan"), 0.2, 0.0)))
    assert plan.status == "invalid_world"


def test_goal_change_keeps_what_was_learned() -> None:
    world = load_world("paper_unknown")
    planner = UnknownPlanner(sensor_horizon=10, grid_resolution=0.05)
    assert planner.plan(_request(world, world.start)).status == "ok"
    assert planner.learned is not None
    seen = planner.learned.known.copy()
    plan = planner.plan(_request(world, world.start, goal=(2.3, 0.2)))
    assert plan.status == "ok"
    assert planner.learned.known[seen].all()  # kept
    assert np.allclose(plan.waypoints[0], world.start[:2])


def test_start_whose_cell_the_raster_blocks() -> None:
    # 0.095 m from obstacle 0's face (radius 0.09 m): clear, but its cell touches the grown
    # obstacle in the conservative raster. The robot's own cell counts as free.
    world = load_world("paper_unknown")
    plan = UnknownPlanner().plan(_request(world, (0.355, 0.3, 0.0)))
    assert plan.status == "ok", plan.message
    assert len(plan.feasible_sets) >= 1
