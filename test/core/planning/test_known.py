"""plan_known end to end: Hypothesis properties over random worlds, the paper's map, statuses."""

from __future__ import annotations

import dataclasses
import itertools
import json

import numpy as np
import pytest
import shapely
from hypothesis import example, given, settings

from hierplan.geometry import ConvexPolygon, is_convex, signed_area
from hierplan.planning import (
    STATUS_INVALID_WORLD,
    STATUS_OK,
    STATUS_UNREACHABLE,
    GlobalPlan,
    PlanningError,
    plan_known,
)
from hierplan.world import Robot, World, load_world
from test.core.planning.conftest import worlds
from test.core.planning.visibility import visibility_shortest_path

PAPER = load_world("paper_known")


def assert_valid_plan(world: World, plan: GlobalPlan) -> None:
    """Every guarantee of an ok plan (the issue's property list)."""
    assert plan.status == STATUS_OK, plan.message
    r = world.robot.radius
    w, h = world.field_size
    wp = plan.waypoints
    assert np.allclose(wp[0], world.start[:2])
    assert np.allclose(wp[-1], world.goal)
    assert plan.path_length == pytest.approx(float(np.hypot(*np.diff(wp, axis=0).T).sum()))
    sets = plan.feasible_sets
    assert sets
    assert plan.cspace is not None
    grown = [shapely.Polygon(g) for g in plan.cspace.grown]
    exact = [shapely.Polygon(o.vertices) for o in world.obstacles]
    polys = []
    for s in sets:
        assert is_convex(s.vertices)
        assert signed_area(s.vertices) > 0
        assert np.all(s.b[:, None] + 1e-9 >= s.A @ s.vertices.T)
        # Inside the shrunk field.
        assert np.all(s.vertices >= r - 1e-9)
        assert np.all(s.vertices[:, 0] <= w - r + 1e-9)
        assert np.all(s.vertices[:, 1] <= h - r + 1e-9)
        p = shapely.Polygon(s.vertices)
        polys.append(p)
        # Clear of every grown obstacle (up to a sliver of the 1e-9 m snapping grid's width),
        # and so of the exact disc-grown obstacle.
        for g, o in zip(grown, exact, strict=True):
            assert shapely.area(shapely.intersection(p, g)) <= 1e-8 * p.length
            assert shapely.distance(p, o) >= r - 1e-9
    # Overlap by convex clipping (GEOS's overlay has returned a MULTIPOINT for two clearly
    # overlapping sets sharing a nearly identical edge; see ConvexPolygon.intersection).
    for a, b in itertools.pairwise(sets):
        assert a.overlap_area(b) > 1e-12, "consecutive sets must overlap"
    assert sets[0].contains(world.start[:2], tol=1e-9)
    assert sets[-1].contains(world.goal, tol=1e-9)
    union = shapely.buffer(shapely.union_all(polys), 1e-8)
    line = shapely.LineString(wp) if wp.shape[0] >= 2 else shapely.Point(wp[0])
    assert union.covers(line), "the waypoint polyline must lie in the union of the sets"


# A world where the start is in a pocket closed by a wall of obstacles.
WALLED = World(
    field_size=(3.0, 2.0),
    robot=Robot(radius=0.1),
    start=(0.3, 1.0, 0.0),
    goal=(2.7, 1.0),
    obstacles=tuple(
        ConvexPolygon.from_vertices([[1.4, y], [1.6, y], [1.6, y + 0.5], [1.4, y + 0.5]])
        for y in (0.0, 0.45, 0.9, 1.35, 1.5)
    ),
    obstacle_ids=(10, 11, 12, 13, 14),
)


@settings(max_examples=40)
@given(world=worlds())
@example(world=PAPER)
def test_plans_over_random_worlds_keep_every_guarantee(world: World) -> None:
    funnel = plan_known(world, "funnel")
    centroid = plan_known(world, "centroid")
    assert funnel.status == centroid.status
    if funnel.status == STATUS_UNREACHABLE:
        assert funnel.cspace is not None
        assert visibility_shortest_path(funnel.cspace.free, world.start[:2], world.goal) == np.inf
        return
    if funnel.status == STATUS_INVALID_WORLD:
        # Only the outer approximation can reject a start/goal that passed the exact test.
        assert "outer polygonal approximation" in funnel.message
        return
    assert_valid_plan(world, funnel)
    assert_valid_plan(world, centroid)
    # Algorithm A's triangle sets (the fallback of the default inflated sets) keep them too.
    assert_valid_plan(world, plan_known(world, "funnel", sets="triangles"))
    assert funnel.path_length <= centroid.path_length + 1e-9
    # The weighted search large maps use keeps every guarantee except optimality.
    weighted = plan_known(world, "funnel", certify=False)
    assert_valid_plan(world, weighted)
    assert funnel.cspace is not None
    best = visibility_shortest_path(funnel.cspace.free, world.start[:2], world.goal)
    assert best <= funnel.path_length + 1e-7
    assert best <= weighted.path_length + 1e-7


def test_paper_map_funnel_is_close_to_the_true_shortest_path() -> None:
    plan = plan_known(PAPER)
    assert_valid_plan(PAPER, plan)
    assert plan.cspace is not None
    best = visibility_shortest_path(plan.cspace.free, PAPER.start[:2], PAPER.goal)
    assert plan.path_length <= 1.02 * best
    assert plan.method == "funnel"
    assert plan.expanded > 0


def test_walled_goal_is_unreachable() -> None:
    plan = plan_known(WALLED)
    assert plan.status == STATUS_UNREACHABLE
    assert "no path" in plan.message
    assert plan.feasible_sets == []
    assert plan.waypoints.shape == (0, 2)
    assert json.loads(plan.to_json())["status"] == "unreachable"


def test_start_inside_an_obstacle_is_invalid_and_named() -> None:
    world = World(
        field_size=WALLED.field_size,
        robot=WALLED.robot,
        start=(1.5, 0.2, 0.0),
        goal=WALLED.goal,
        obstacles=WALLED.obstacles,
        obstacle_ids=WALLED.obstacle_ids,
    )
    plan = plan_known(world)
    assert plan.status == STATUS_INVALID_WORLD
    assert "start (1.500, 0.200) is" in plan.message
    assert "inside obstacle 10" in plan.message


def test_goal_within_the_approximation_margin_is_invalid_with_depth() -> None:
    square = ConvexPolygon.from_vertices([[1, 1], [2, 1], [2, 2], [1, 2]])
    base = World(
        (3.0, 3.0), Robot(radius=0.1), (0.3, 0.3, 0.0), (2.7, 2.7), (square,), obstacle_ids=(7,)
    )
    cs = plan_known(base).cspace
    assert cs is not None
    # The grown vertex nearest the corner (1, 1): just inside it, still clear of the exact disc.
    g = cs.grown[0]
    v = g[np.argmin(np.hypot(*(g - [0.9, 0.9]).T))]
    p = np.array([1.0, 1.0]) + 0.995 * (v - [1.0, 1.0])
    assert np.hypot(*(p - 1.0)) > 0.1
    world = dataclasses.replace(base, goal=(float(p[0]), float(p[1])))
    assert not world.collisions()
    plan = plan_known(world)
    assert plan.status == STATUS_INVALID_WORLD
    assert "goal" in plan.message
    assert "grown obstacle 7" in plan.message
    assert "outer polygonal approximation" in plan.message


def test_goal_near_the_field_edge_is_invalid() -> None:
    world = World((3.0, 2.0), Robot(radius=0.1), (0.5, 0.5, 0.0), (2.95, 1.0), ())
    plan = plan_known(world)
    assert plan.status == STATUS_INVALID_WORLD
    assert "goal" in plan.message
    assert "field boundary" in plan.message


def test_world_without_obstacle_ids_is_numbered_not_a_crash() -> None:
    square = ConvexPolygon.from_vertices([[1, 1], [2, 1], [2, 2], [1, 2]])
    world = World((3.0, 3.0), Robot(radius=0.1), (1.5, 1.5, 0.0), (2.7, 2.7), (square,))
    plan = plan_known(world)
    assert plan.status == STATUS_INVALID_WORLD
    assert "inside obstacle 0" in plan.message


def test_nan_start_is_invalid() -> None:
    world = World((3.0, 2.0), Robot(), (float("nan"), 0.5, 0.0), (2.0, 1.0), ())
    assert plan_known(world).status == STATUS_INVALID_WORLD


def test_start_equal_to_goal_plans_a_point() -> None:
    world = World((3.0, 2.0), Robot(), (1.0, 1.0, 0.0), (1.0, 1.0), ())
    plan = plan_known(world)
    assert plan.status == STATUS_OK
    assert plan.path_length == 0.0
    assert len(plan.feasible_sets) >= 1
    assert plan.feasible_sets[0].contains((1.0, 1.0))


def test_unknown_set_method_raises() -> None:
    with pytest.raises(PlanningError, match="unknown feasible-set method 'hull'"):
        plan_known(PAPER, sets="hull")


def test_unknown_method_raises() -> None:
    with pytest.raises(PlanningError, match="unknown planning method 'dijkstra'"):
        plan_known(PAPER, "dijkstra")


def test_json_has_exactly_the_documented_shape() -> None:
    d = json.loads(plan_known(PAPER, "centroid").to_json())
    assert list(d) == [
        "status",
        "message",
        "method",
        "waypoints",
        "feasible_sets",
        "path_length",
        "timing_ms",
    ]
    assert list(d["timing_ms"]) == ["cspace", "triangulation", "search", "feasible_sets", "total"]
    assert d["method"] == "centroid"
    assert all(len(p) == 2 for p in d["waypoints"])
    assert all(len(p) == 2 for s in d["feasible_sets"] for p in s)
    assert d["timing_ms"]["total"] >= d["timing_ms"]["search"] >= 0.0


def test_replans_on_the_same_map_reuse_the_mesh_and_a_changed_map_does_not() -> None:
    a = plan_known(PAPER)
    moved = dataclasses.replace(PAPER, start=(0.3, 1.8, 0.0))
    b = plan_known(moved)
    assert b.triangulation is a.triangulation  # same map: cached
    assert_valid_plan(moved, b)
    assert b.path_length == pytest.approx(plan_known(moved, cache=False).path_length)
    shifted = ConvexPolygon.from_vertices(PAPER.obstacles[0].vertices + np.array([0.0, 0.01]))
    changed = dataclasses.replace(PAPER, obstacles=(shifted, *PAPER.obstacles[1:]))
    c = plan_known(changed)
    assert c.triangulation is not a.triangulation
    assert_valid_plan(changed, c)
    bigger = dataclasses.replace(PAPER, robot=Robot(radius=0.1))
    assert plan_known(bigger).cspace is not a.cspace
