"""The known planner among non-convex obstacles: around a U-shaped trap that lies across the
straight line to the goal, and out of the trap's notch when the robot starts in it."""

from __future__ import annotations

import dataclasses

import shapely

from hierplan.planning.known import plan_known
from hierplan.world import World, load_world

PLANNED = 0.11  # the bare radius 0.09 m plus the 2 cm safety margin


def _world(**kw: object) -> World:
    w = load_world("concave_field")
    return dataclasses.replace(w, robot=dataclasses.replace(w.robot, radius=PLANNED), **kw)


def _assert_clear(plan, world: World) -> None:  # type: ignore[no-untyped-def]
    line = shapely.LineString(plan.waypoints)
    for o in world.outlines:
        outline = shapely.Polygon(o.vertices)
        assert line.distance(outline) >= PLANNED - 1e-6
        for s in plan.feasible_sets:
            assert shapely.Polygon(s.vertices).distance(outline) >= PLANNED - 1e-6
    union = shapely.union_all([shapely.Polygon(s.vertices) for s in plan.feasible_sets])
    assert union.buffer(1e-6).covers(line)


def test_the_path_goes_around_a_u_trap_on_the_straight_line() -> None:
    world = _world()
    u = shapely.Polygon(world.outlines[0].vertices)
    straight = shapely.LineString([world.start[:2], world.goal])
    notch = u.convex_hull.difference(u)
    assert straight.intersects(notch)  # heading straight for the goal leads into the U
    plan = plan_known(world)
    assert plan.ok, plan.message
    _assert_clear(plan, world)
    assert not shapely.LineString(plan.waypoints).intersects(u.convex_hull)


def test_a_start_inside_the_notch_leads_out_through_its_opening() -> None:
    world = _world(start=(1.75, 1.2, 0.0))
    plan = plan_known(world)
    assert plan.ok, plan.message
    _assert_clear(plan, world)
    assert min(x for x, _ in plan.waypoints) < 1.5  # out through the open side (x = 1.5)
