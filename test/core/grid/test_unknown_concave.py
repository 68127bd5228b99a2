"""The unknown planner among non-convex obstacles: with a short sensor horizon the robot drives
into a U-shaped trap on the straight line to the goal, senses its back wall, leaves the notch
and reaches the goal around it, every plan clear of the obstacles."""

from __future__ import annotations

import dataclasses
import math

import shapely

import hierplan.grid  # noqa: F401 -- registers the "unknown" planner
from hierplan.planning import PlanRequest, make_planner
from hierplan.world import load_world

PLANNED = 0.11  # the bare radius 0.09 m plus the 2 cm safety margin


def test_the_robot_escapes_a_u_trap_and_reaches_the_goal() -> None:
    world = load_world("concave_field")
    robot = dataclasses.replace(world.robot, radius=PLANNED)
    planner = make_planner("unknown", sensor_horizon=3, grid_resolution=world.width / 50)
    outlines = [shapely.Polygon(o.vertices) for o in world.outlines]
    u = outlines[0]
    notch = u.convex_hull.difference(u)
    start = world.start
    visited = [start[:2]]
    for _ in range(120):
        request = PlanRequest(
            field_size=world.field_size,
            robot=robot,
            obstacles=world.obstacles,
            start=start,
            goal=world.goal,
            obstacle_ids=world.obstacle_ids,
        )
        plan = planner.plan(request)
        assert plan.ok, plan.message
        for s in plan.feasible_sets:
            poly = shapely.Polygon(s.vertices)
            # Clear by the planned radius, up to the polygonal growth tolerance.
            assert min(poly.distance(o) for o in outlines) >= PLANNED - 6e-3
        line = shapely.LineString(plan.waypoints)
        q = line.interpolate(min(0.15, line.length))
        back = line.interpolate(max(0.0, min(0.15, line.length) - 1e-3))
        start = (q.x, q.y, math.atan2(q.y - back.y, q.x - back.x))
        visited.append((q.x, q.y))
        if math.dist(visited[-1], world.goal) < 1e-6:
            break
    assert math.dist(visited[-1], world.goal) < 1e-6, "the goal was not reached"
    assert any(notch.contains(shapely.Point(p)) for p in visited)  # it drove into the trap
    assert all(
        min(shapely.Point(p).distance(o) for o in outlines) > PLANNED - 1e-6 for p in visited
    )
