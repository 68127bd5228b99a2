"""Feasible sets along a given path (the unknown-map planner's entry point) and Algorithm A."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import shapely
from hypothesis import given, settings

from hierplan.geometry import is_convex
from hierplan.planning import (
    PathOutsideFreeSpaceError,
    build_cspace,
    feasible_sets_along_path,
    feasible_sets_for_channel,
    path_channel,
    plan_known,
    triangulate,
)
from hierplan.world import World, load_world
from test.core.planning.conftest import worlds

PAPER = load_world("paper_known")


def _check_sets(free: shapely.Geometry, sets: list, line: shapely.Geometry) -> None:  # type: ignore[type-arg]
    polys = [shapely.Polygon(s.vertices) for s in sets]
    slack = shapely.buffer(free, 1e-8)
    for s, p in zip(sets, polys, strict=True):
        assert is_convex(s.vertices)
        assert slack.covers(p)
    for a, b in itertools.pairwise(polys):
        assert shapely.area(shapely.intersection(a, b)) > 1e-12
    assert shapely.buffer(shapely.union_all(polys), 1e-8).covers(line)


def test_sets_along_the_planners_own_path_match_the_guarantees() -> None:
    plan = plan_known(PAPER, "centroid")
    assert plan.cspace is not None
    free = plan.cspace.free
    sets = feasible_sets_along_path(free, plan.waypoints[1:-1], PAPER.start, PAPER.goal)
    _check_sets(free, sets, shapely.LineString(plan.waypoints))
    assert sets[0].contains(PAPER.start[:2])
    assert sets[-1].contains(PAPER.goal)


def test_sets_along_a_path_through_a_vertex_still_overlap() -> None:
    # Free region: a square with a diamond hole; the path grazes the hole's left and top tips.
    free = shapely.box(0, 0, 4, 4).difference(shapely.Polygon([(2, 1), (3, 2), (2, 3), (1, 2)]))
    path = np.array([[0.5, 0.5], [1.0, 2.0], [2.0, 3.0], [3.5, 3.5]])
    sets = feasible_sets_along_path(free, path[1:-1], path[0], path[-1])
    _check_sets(free, sets, shapely.LineString(path))


def test_sets_without_growth_are_unions_of_channel_triangles() -> None:
    cs = build_cspace(PAPER.field_size, PAPER.obstacles, PAPER.robot.radius)
    tri = triangulate(cs.free)
    plan = plan_known(PAPER)
    channel = path_channel(tri, plan.waypoints)
    grown = feasible_sets_for_channel(tri, channel, grow=True)
    plain = feasible_sets_for_channel(tri, channel, grow=False)
    assert len(grown) == len(plain)
    assert sum(s.area for s in grown) >= sum(s.area for s in plain)
    chan = shapely.union_all(shapely.polygons(tri.points[tri.triangles[channel]]))
    for s in plain:
        assert shapely.buffer(chan, 1e-9).covers(shapely.Polygon(s.vertices))


def test_path_through_an_obstacle_is_rejected() -> None:
    cs = build_cspace(PAPER.field_size, PAPER.obstacles, PAPER.robot.radius)
    with pytest.raises(PathOutsideFreeSpaceError, match="outside the free region"):
        feasible_sets_along_path(cs.free, [[1.9, 1.45]], PAPER.start, PAPER.goal)


def test_start_outside_the_free_region_is_rejected() -> None:
    cs = build_cspace(PAPER.field_size, PAPER.obstacles, PAPER.robot.radius)
    with pytest.raises(PathOutsideFreeSpaceError, match="outside the free region"):
        feasible_sets_along_path(cs.free, [], (0.01, 0.01), (0.5, 0.5))


def test_nan_path_is_rejected() -> None:
    cs = build_cspace(PAPER.field_size, PAPER.obstacles, PAPER.robot.radius)
    with pytest.raises(PathOutsideFreeSpaceError, match="NaN"):
        feasible_sets_along_path(cs.free, [[float("nan"), 1.0]], PAPER.start, PAPER.goal)


def test_single_point_path_gives_the_containing_set() -> None:
    cs = build_cspace(PAPER.field_size, PAPER.obstacles, PAPER.robot.radius)
    sets = feasible_sets_along_path(cs.free, [], (0.5, 0.5), (0.5, 0.5))
    assert len(sets) == 1
    assert sets[0].contains((0.5, 0.5))


@settings(max_examples=30)
@given(world=worlds(max_obstacles=6))
def test_sets_along_funnel_paths_of_random_worlds(world: World) -> None:
    # Funnel paths bend exactly at obstacle corners: the crossed triangles meet at vertices
    # there and must be bridged into an edge-connected channel.
    plan = plan_known(world)
    if not plan.ok:
        return
    assert plan.cspace is not None
    free = plan.cspace.free
    sets = feasible_sets_along_path(free, plan.waypoints[1:-1], world.start, world.goal)
    line = (
        shapely.LineString(plan.waypoints)
        if len(plan.waypoints) > 1
        else shapely.Point(plan.waypoints[0])
    )
    _check_sets(free, sets, line)
    assert sets[0].contains(world.start[:2], tol=1e-9)
    assert sets[-1].contains(world.goal, tol=1e-9)
