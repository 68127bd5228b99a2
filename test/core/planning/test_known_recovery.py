"""plan_known's way back into the configuration space (``recovery_margin``): a start that
tracking error carried into the safety margin gets a plan that leads it back; the feasible-set
guarantees hold; a start inside the bare radius is still refused."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
import shapely

from hierplan.geometry import ConvexPolygon, is_convex, signed_area
from hierplan.planning import (
    STATUS_INVALID_WORLD,
    STATUS_OK,
    GlobalPlan,
    KnownPlanner,
    PlanningError,
    PlanRequest,
    make_planner,
    plan_known,
)
from hierplan.planning.wayback import clearance
from hierplan.trajectory import min_clearance, simulate
from hierplan.world import World, load_world
from test.core.trajectory.worlds import random_world

#: The graph's planned disc: the paper robot's 0.09 m radius plus the 0.02 m safety margin.
MARGIN = 0.02
RADIUS = 0.09 + MARGIN
BARE = RADIUS - MARGIN


def _planned(world: World) -> World:
    """``world`` with the graph's planned radius."""
    return dataclasses.replace(world, robot=dataclasses.replace(world.robot, radius=RADIUS))


PAPER = _planned(load_world("paper_known"))


def _at(world: World, x: float, y: float, heading: float = 0.0) -> World:
    return dataclasses.replace(world, start=(float(x), float(y), float(heading)))


def _clear_of(world: World, poly: shapely.Geometry, radius: float) -> bool:
    """Whether the set ``poly`` keeps a disc of ``radius`` centred in it off every obstacle
    and inside the field (1e-9 m round-off)."""
    x0, y0, x1, y1 = shapely.bounds(poly)
    w, h = world.field_size
    if min(x0, y0) < radius - 1e-9 or x1 > w - radius + 1e-9 or y1 > h - radius + 1e-9:
        return False
    return all(
        shapely.distance(poly, shapely.Polygon(o.vertices)) >= radius - 1e-9
        for o in world.obstacles
    )


def assert_way_back(world: World, plan: GlobalPlan, margin: float = MARGIN) -> None:
    """The guarantees of a plan that leads a start inside the margin back: every set convex
    and free for the disc it was built for (the way back's for a disc between the bare radius
    and the start's clearance, the others for the radius), consecutive sets overlapping, the
    start in the first set, the goal in the last, the waypoints start -> point back -> goal."""
    assert plan.status == STATUS_OK, plan.message
    way = plan.way_back
    assert way is not None
    r = world.robot.radius
    bare = r - margin
    c = clearance(world.field_size, world.obstacles, world.start[:2])
    assert way.clearance == pytest.approx(c)
    assert plan.message.startswith("way back into the C-space")
    if c < r:
        assert f"{r - c:.4f} m inside the {margin:.3f} m safety margin" in plan.message
    assert bare - 1e-12 <= way.near.radius <= min(r, c)
    wp = plan.waypoints
    assert np.allclose(wp[0], world.start[:2])
    assert np.allclose(wp[1], way.point)
    assert np.allclose(wp[-1], world.goal)
    assert plan.path_length == pytest.approx(float(np.hypot(*np.diff(wp, axis=0).T).sum()))
    sets = plan.feasible_sets
    assert 1 <= way.sets < len(sets)
    polys = []
    for k, s in enumerate(sets):
        assert is_convex(s.vertices)
        assert signed_area(s.vertices) > 0
        assert np.all(s.b[:, None] + 1e-9 >= s.A @ s.vertices.T)
        # The vertices survive float32 (the message's Point32) as a convex polygon.
        ConvexPolygon.from_vertices(s.vertices.astype(np.float32).astype(np.float64))
        p = shapely.Polygon(s.vertices)
        polys.append(p)
        assert _clear_of(world, p, way.near.radius if k < way.sets else r), k
    # The way back's sets are free for the bare radius at least, the rest for the radius.
    assert all(_clear_of(world, p, bare) for p in polys)
    for a, b in itertools.pairwise(sets):
        v = a.intersection(b)
        assert v.shape[0] >= 3
        assert signed_area(v) > 1e-7
    assert sets[0].contains(world.start[:2], tol=1e-9)
    assert any(s.contains(way.point, tol=1e-9) for s in sets[: way.sets])
    assert sets[-1].contains(world.goal, tol=1e-9)
    # The point back lies inside the configuration space of the radius.
    assert clearance(world.field_size, world.obstacles, way.point) >= r
    # The path is covered by the sets.
    union = shapely.buffer(shapely.union_all(polys), 1e-7)
    assert union.covers(shapely.LineString(wp))


def _margin_starts(
    world: World, rng: np.random.Generator, near: shapely.Geometry, n: int
) -> list[tuple[float, float]]:
    """``n`` random points within ``near`` whose clearance lies strictly inside the margin."""
    x0, y0, x1, y1 = shapely.bounds(near)
    r = world.robot.radius
    out: list[tuple[float, float]] = []
    for _ in range(20000):
        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        if not shapely.contains_xy(near, x, y):
            continue
        c = clearance(world.field_size, world.obstacles, (x, y))
        if BARE + 1e-4 < c < r - 1e-4:
            out.append((float(x), float(y)))
            if len(out) == n:
                break
    assert len(out) == n
    return out


def _zones(world: World) -> list[shapely.Geometry]:
    """The margin around each obstacle, and along each edge of the field (one zone each)."""
    w, h = world.field_size
    r = world.robot.radius
    zones = [shapely.Polygon(o.vertices).buffer(r) for o in world.obstacles]
    zones += [
        shapely.box(0.0, 0.3, r, h - 0.3),
        shapely.box(w - r, 0.3, w, h - 0.3),
        shapely.box(0.3, 0.0, w - 0.3, r),
        shapely.box(0.3, h - r, w - 0.3, h),
    ]
    return zones


@pytest.mark.parametrize("zone", range(10))
def test_random_starts_in_the_margin_of_the_paper_map_are_led_back(zone: int) -> None:
    rng = np.random.default_rng(1000 + zone)
    near = _zones(PAPER)[zone]
    for x, y in _margin_starts(PAPER, rng, near, 4):
        world = _at(PAPER, x, y, rng.uniform(-math.pi, math.pi))
        assert plan_known(world).status == STATUS_INVALID_WORLD  # no recovery: refused
        assert_way_back(world, plan_known(world, recovery_margin=MARGIN))


@pytest.mark.parametrize("seed", [100, 101, 102, 107])
def test_random_starts_in_the_margin_of_random_worlds_are_led_back(seed: int) -> None:
    world = _planned(random_world(6, seed))
    rng = np.random.default_rng(seed)
    zones = _zones(world)
    for k in rng.choice(len(zones), size=4, replace=False):
        for x, y in _margin_starts(world, rng, zones[int(k)], 2):
            w = _at(world, x, y, rng.uniform(-math.pi, math.pi))
            for sets in ("inflate", "triangles"):
                assert_way_back(w, plan_known(w, recovery_margin=MARGIN, sets=sets))


def test_the_centroid_search_leads_back_too() -> None:
    world = _at(PAPER, 1.5, 0.23, math.pi)
    assert_way_back(world, plan_known(world, method="centroid", recovery_margin=MARGIN))


def test_a_start_just_outside_the_polygonal_cspace_is_led_back() -> None:
    """Clear by the radius (the exact disc test passes) but inside the grown obstacle's outer
    polygonal approximation: refused without the recovery margin, led back with it."""
    ob = PAPER.obstacles[1]
    # Below the corner (1.75, 0.30) on the bisector of its two edges' normals, where the
    # polygonal approximation exceeds the exact rounded corner the most.
    v = ob.vertices
    i = int(np.argmin(np.hypot(v[:, 0] - 1.75, v[:, 1] - 0.30)))
    n1 = ob.A[(i - 1) % len(v)]
    n2 = ob.A[i]
    bis = (n1 + n2) / np.hypot(*(n1 + n2))
    world = None
    for d in np.linspace(RADIUS, RADIUS + 0.005, 51):
        x, y = v[i] + d * bis
        cand = _at(PAPER, x, y)
        plain = plan_known(cand, tolerance=0.005)
        if plain.status == STATUS_INVALID_WORLD and "grown obstacle" in plain.message:
            world = cand
            break
    assert world is not None
    assert clearance(world.field_size, world.obstacles, world.start[:2]) >= RADIUS
    plan = plan_known(world, tolerance=0.005, recovery_margin=MARGIN)
    assert_way_back(world, plan)
    assert "clear by the radius but inside the grown obstacles' polygonal" in plan.message


def test_a_start_inside_the_bare_radius_has_no_way_back() -> None:
    # 5 mm inside the bare radius of obstacle 1's bottom edge.
    ob = PAPER.obstacles[1]
    for y in np.linspace(0.1, 0.3, 4001):
        if -ob.margin((1.5, y)) <= BARE - 0.005:
            break
    world = _at(PAPER, 1.5, y)
    plan = plan_known(world, recovery_margin=MARGIN)
    assert plan.status == STATUS_INVALID_WORLD
    assert "no way back" in plan.message
    assert "obstacle 1" in plan.message
    # The field's edge too.
    plan = plan_known(_at(PAPER, BARE - 0.001, 1.0), recovery_margin=MARGIN)
    assert plan.status == STATUS_INVALID_WORLD
    assert "field boundary" in plan.message
    assert "no way back" in plan.message


def test_a_start_in_the_margin_without_a_recovery_margin_is_refused_as_before() -> None:
    world = _at(PAPER, 1.5, 0.23)
    plan = plan_known(world)
    assert plan.status == STATUS_INVALID_WORLD
    assert "inside obstacle 1" in plan.message
    assert plan.way_back is None


def test_the_goal_in_the_margin_stays_invalid() -> None:
    world = dataclasses.replace(_at(PAPER, 1.5, 0.23), goal=(1.5, 0.875))
    assert -PAPER.obstacles[1].margin(world.goal) < RADIUS
    plan = plan_known(world, recovery_margin=MARGIN)
    assert plan.status == STATUS_INVALID_WORLD
    assert "goal" in plan.message


def test_a_start_in_the_cspace_gets_the_plain_plan() -> None:
    plain = plan_known(PAPER)
    plan = plan_known(PAPER, recovery_margin=MARGIN)
    assert plan.ok
    assert plan.message == ""
    assert plan.way_back is None
    assert np.array_equal(plan.waypoints, plain.waypoints)
    assert len(plan.feasible_sets) == len(plain.feasible_sets)


@pytest.mark.parametrize("bad", [-0.01, math.nan, math.inf, "0.02", True, None])
def test_bad_recovery_margins_are_refused(bad: object) -> None:
    with pytest.raises(PlanningError, match="recovery_margin"):
        plan_known(PAPER, recovery_margin=bad)  # type: ignore[arg-type]
    with pytest.raises(PlanningError, match="recovery_margin"):
        KnownPlanner(recovery_margin=bad)  # type: ignore[arg-type]
    with pytest.raises(PlanningError, match="recovery_margin"):
        make_planner("known", recovery_margin=bad)


def test_the_known_planner_passes_the_margin_and_notes_the_way_back() -> None:
    planner = KnownPlanner(recovery_margin=MARGIN)
    assert planner.recovery_margin == MARGIN
    request = PlanRequest(
        field_size=PAPER.field_size,
        robot=PAPER.robot,
        obstacles=PAPER.obstacles,
        start=(1.5, 0.23, 0.0),
        goal=PAPER.goal,
    )
    plan = planner.plan(request)
    assert_way_back(_at(PAPER, 1.5, 0.23), plan)
    assert planner.last_note.startswith("way back into the C-space")
    assert planner.plan(dataclasses.replace(request, start=PAPER.start)).ok
    assert planner.last_note == ""
    refused = KnownPlanner().plan(request)
    assert refused.status == STATUS_INVALID_WORLD


def _closed_loop(world: World) -> None:
    plan = plan_known(world, recovery_margin=MARGIN)
    assert_way_back(world, plan)
    res = simulate(world, plan.feasible_sets, plan.waypoints)
    assert res.reached_goal, res.message
    xy = np.array([(s.x, s.y) for s in res.samples])
    assert min_clearance(world, xy) >= BARE
    end = res.samples[-1]
    assert np.hypot(end.x - world.goal[0], end.y - world.goal[1]) < 0.1


# Starts pushed 5-15 mm into the margin off the plain plan's path (as tracking error does), facing
# roughly along it. Offline, 10 of 12 such starts reached the goal (3 of 12 of the same starts
# on the path, inside the C-space, with the plain plan: the receding-horizon planner's cold
# start next to the C-space's edge is fragile); a robot facing an obstacle closer than its
# pivot's reach cannot turn without reversing, in the margin or not.
@pytest.mark.slow
@pytest.mark.parametrize(
    ("seed", "x", "y", "heading"),
    [
        (None, 1.5, 0.225, 0.0),  # below obstacle 1, along the field's bottom edge
        (None, 1.767, 1.894, 0.24),  # past obstacle 2's top corner
        (101, 0.558, 0.349, 0.60),
        (102, 0.686, 0.631, 0.39),
        (100, 1.363, 0.617, 0.78),  # 5 mm inside the margin
    ],
)
def test_the_closed_loop_from_inside_the_margin_reaches_the_goal(
    seed: int | None, x: float, y: float, heading: float
) -> None:
    base = PAPER if seed is None else _planned(random_world(6, seed))
    world = _at(base, x, y, heading)
    c = clearance(world.field_size, world.obstacles, (x, y))
    assert BARE < c < RADIUS
    _closed_loop(world)
