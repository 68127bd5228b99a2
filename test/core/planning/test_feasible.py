"""Feasible sets along a given path (the unknown-map planner's entry point) and Algorithm A."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import shapely
from hypothesis import given, settings

from hierplan.geometry import ConvexPolygon, is_convex
from hierplan.planning import (
    PathOutsideFreeSpaceError,
    PlanningError,
    build_cspace,
    feasible_sets_along_path,
    feasible_sets_for_channel,
    feasible_sets_inflated,
    path_channel,
    plan_known,
    triangulate,
)
from hierplan.world import Robot, World, load_world
from test.core.planning.conftest import worlds

PAPER = load_world("paper_known")


def _check_sets(free: shapely.Geometry, sets: list, line: shapely.Geometry) -> None:  # type: ignore[type-arg]
    polys = [shapely.Polygon(s.vertices) for s in sets]
    slack = shapely.buffer(free, 1e-8)
    for s, p in zip(sets, polys, strict=True):
        assert is_convex(s.vertices)
        assert slack.covers(p)
    for a, b in itertools.pairwise(sets):
        assert a.overlap_area(b) > 1e-12  # convex clipping, not GEOS's overlay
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


# -- inflated sets (plan_known's default) ------------------------------------------------------


def _inflated(world: World, waypoints: np.ndarray) -> list:  # type: ignore[type-arg]
    cs = build_cspace(world.field_size, world.obstacles, world.robot.radius)
    x0, y0, x1, y1 = shapely.bounds(cs.shrunk_field)
    return feasible_sets_inflated(waypoints, (x0, y0, x1, y1), cs.grown)


def test_inflated_sets_span_a_passage_between_two_obstacles() -> None:
    # Two squares 0.4 m apart (0.22 m for the robot centre): Algorithm A's sets there are strips
    # across the gap between the grown 10-gons; the inflated set of the straight path through
    # the gap fills the gap.
    world = World(
        field_size=(2.0, 2.0),
        robot=Robot(radius=0.09),
        start=(1.0, 0.2, 0.0),
        goal=(1.0, 1.8),
        obstacles=(
            ConvexPolygon.from_vertices([[0.3, 0.8], [0.8, 0.8], [0.8, 1.2], [0.3, 1.2]]),
            ConvexPolygon.from_vertices([[1.2, 0.8], [1.7, 0.8], [1.7, 1.2], [1.2, 1.2]]),
        ),
    )
    plan = plan_known(world)
    assert plan.ok, plan.message
    # One straight segment: the set around the start, then the segment's set.
    assert len(plan.feasible_sets) == 2
    s = plan.feasible_sets[1]
    assert s.contains((1.0, 0.2))
    assert s.contains((1.0, 1.8))
    # Across the gap it reaches both grown obstacles (0.8 + 0.09 .. 1.2 - 0.09, to 1 mm).
    assert s.contains((0.891, 1.0), tol=1e-9)
    assert s.contains((1.109, 1.0), tol=1e-9)
    tri = plan_known(world, sets="triangles").feasible_sets
    assert min(t.area for t in tri) < s.area


def test_a_segment_grazing_an_obstacle_is_split_there() -> None:
    # A straight path passing 1 cm below a grown square's corner halfway along: one set holding
    # the whole segment would be 1 cm thick above it all along; split at the corner, the two
    # sets tilt away from it and are much fatter.
    corner = np.array([1.0, 1.01])
    sq = ConvexPolygon.from_vertices(corner + np.array([[0, 0], [0.2, 0.2], [0, 0.4], [-0.2, 0.2]]))
    cs = build_cspace((2.0, 2.0), [sq], 0.0)  # radius 0: the grown square is the square
    wp = np.array([[0.2, 1.0], [1.8, 1.0]])
    x0, y0, x1, y1 = shapely.bounds(cs.shrunk_field)
    sets = feasible_sets_inflated(wp, (x0, y0, x1, y1), cs.grown)
    whole = feasible_sets_inflated(wp, (x0, y0, x1, y1), cs.grown, split_gap=0.0)
    # The start's set, then one set per part.
    assert len(sets) == 3
    assert len(whole) == 2
    _check_sets(cs.free, sets, shapely.LineString(wp))
    assert min(s.area for s in sets[1:]) > whole[1].area / 2
    # Above the path near its start there is room in the split set, none in the whole one.
    assert sets[1].contains((0.4, 1.05))
    assert not whole[1].contains((0.4, 1.05))


def test_the_first_inflated_set_surrounds_the_start() -> None:
    # The robot may start facing anywhere and cannot reverse: the first set is the region
    # around the start point itself, overlapping the first segment's set.
    plan = plan_known(PAPER)
    first = plan.feasible_sets[0]
    x, y = PAPER.start[:2]
    assert first.margin((x, y)) >= 0.15  # the field edge is 0.16 m away: room to turn


def test_inflated_sets_of_the_paper_map_are_few_fat_and_valid() -> None:
    plan = plan_known(PAPER)
    assert plan.cspace is not None
    sets = plan.feasible_sets
    assert len(sets) >= len(plan.waypoints) - 1
    _check_sets(plan.cspace.free, sets, shapely.LineString(plan.waypoints))
    tri = plan_known(PAPER, sets="triangles").feasible_sets
    assert len(sets) < len(tri)
    assert min(s.area for s in sets) > min(t.area for t in tri)


def test_inflated_sets_refuse_a_segment_through_an_obstacle() -> None:
    with pytest.raises(PlanningError, match="enters grown obstacle"):
        _inflated(PAPER, np.array([PAPER.start[:2], [1.9, 1.45], PAPER.goal]))


def test_inflated_sets_refuse_a_single_point() -> None:
    with pytest.raises(PlanningError, match="at least 2 distinct points"):
        _inflated(PAPER, np.array([[0.5, 0.5], [0.5, 0.5]]))


@settings(max_examples=30)
@given(world=worlds(max_obstacles=6))
def test_inflated_sets_of_random_funnel_paths(world: World) -> None:
    plan = plan_known(world, sets="triangles")
    if not plan.ok:
        return
    assert plan.cspace is not None
    wp = plan.waypoints
    wp = wp[np.concatenate([[True], np.hypot(*np.diff(wp, axis=0).T) > 0.0])]
    if len(wp) < 2:
        return
    refused = ""
    try:
        sets = _inflated(world, wp)
    except PlanningError as exc:
        refused = str(exc)
    if refused:
        # Refusals are allowed (plan_known then falls back), but only for a thin overlap.
        assert "overlap by less than" in refused
        return
    # One set per segment, more where a segment passes close to an obstacle (split there).
    assert len(sets) >= len(wp) - 1
    _check_sets(plan.cspace.free, sets, shapely.LineString(wp))
    assert sets[0].contains(wp[0], tol=1e-8)
    assert sets[-1].contains(wp[-1], tol=1e-8)


def _both_backends(world: World) -> tuple[object, object, np.ndarray, object] | None:
    plan = plan_known(world, sets="triangles")
    if not plan.ok or len(plan.waypoints) < 2:
        return None
    assert plan.cspace is not None
    x0, y0, x1, y1 = shapely.bounds(plan.cspace.shrunk_field)
    results: list[object] = []
    for backend in ("python", "native"):
        try:
            results.append(
                feasible_sets_inflated(
                    plan.waypoints, (x0, y0, x1, y1), plan.cspace.grown, backend=backend
                )
            )
        except PlanningError as exc:
            results.append(str(exc))
    return results[0], results[1], plan.waypoints, plan.cspace


@settings(max_examples=30)
@given(world=worlds(max_obstacles=8))
def test_native_inflated_sets_keep_every_guarantee(world: World) -> None:
    from hierplan.planning import native

    if not native.available():
        pytest.skip("native planning kernels not built")
    got = _both_backends(world)
    if got is None:
        return
    _, nat, wp, cs = got
    if isinstance(nat, str):
        # The refusals a funnel path can meet (start == goal gives a one-point path).
        assert "overlap by less than" in nat or "at least 2 distinct points" in nat
        return
    assert isinstance(nat, list)
    _check_sets(cs.free, nat, shapely.LineString(wp))  # type: ignore[attr-defined]
    assert nat[0].contains(wp[0], tol=1e-8)
    assert nat[-1].contains(wp[-1], tol=1e-8)


def test_native_inflated_sets_match_the_python_construction() -> None:
    """Decision for decision on seeded random worlds (an exact tie between two candidate
    lines may be broken the other way by round-off, so Hypothesis's adversarial worlds, such
    as symmetric obstacles, are checked for the guarantees above instead)."""
    from bench.bench_global import random_world
    from hierplan.planning import native

    if not native.available():
        pytest.skip("native planning kernels not built")
    rng = np.random.default_rng(3)
    compared = 0
    for world in [PAPER] + [random_world(n, rng) for n in (6, 10, 25, 25, 50, 100)]:
        got = _both_backends(world)
        assert got is not None
        py, nat, _, _ = got
        assert isinstance(py, list)
        assert isinstance(nat, list)
        assert len(py) == len(nat)
        for a, b in zip(py, nat, strict=True):
            pa, pb = shapely.Polygon(a.vertices), shapely.Polygon(b.vertices)
            # The same polygon up to round-off (its first vertex may differ).
            assert shapely.area(shapely.symmetric_difference(pa, pb)) <= 1e-9 * pa.area
            compared += 1
    assert compared >= 20


def test_inflated_sets_reject_an_unknown_backend() -> None:
    with pytest.raises(PlanningError, match="unknown backend"):
        _inflated_backend(PAPER, "fortran")


def _inflated_backend(world: World, backend: str) -> list:  # type: ignore[type-arg]
    cs = build_cspace(world.field_size, world.obstacles, world.robot.radius)
    x0, y0, x1, y1 = shapely.bounds(cs.shrunk_field)
    wp = np.array([world.start[:2], world.goal])
    return feasible_sets_inflated(wp, (x0, y0, x1, y1), cs.grown, backend=backend)
