"""Channel search and the funnel algorithm on small hand-made regions."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from hierplan.planning import (
    channel_portals,
    funnel,
    polyline_length,
    search_centroid,
    search_funnel,
    triangulate,
)
from hierplan.world import World
from test.core.planning.conftest import worlds
from test.core.planning.visibility import visibility_shortest_path

# An L-shaped corridor: the shortest path from the bottom-right to the top-left bends at the
# inner corner (1, 1).
L_SHAPE = shapely.Polygon([(0, 0), (3, 0), (3, 1), (1, 1), (1, 3), (0, 3)])


def test_funnel_in_a_straight_corridor_is_the_straight_line() -> None:
    path = funnel((0.0, 0.5), (3.0, 0.5), [((1.0, 1.0), (1.0, 0.0)), ((2.0, 1.0), (2.0, 0.0))])
    assert path.tolist() == [[0.0, 0.5], [3.0, 0.5]]


def test_funnel_bends_at_the_inner_corner() -> None:
    tri = triangulate(L_SHAPE)
    s, g = (2.8, 0.2), (0.2, 2.8)
    res = search_funnel(tri, s, g, tri.locate(s), tri.locate(g))
    assert res is not None
    assert any(np.allclose(p, (1.0, 1.0)) for p in res.waypoints)
    assert res.length == pytest.approx(2 * np.hypot(1.8, 0.8))
    assert res.length == pytest.approx(visibility_shortest_path(L_SHAPE, s, g))


def test_portals_are_left_and_right_of_the_walk() -> None:
    tri = triangulate(L_SHAPE)
    s, g = (2.8, 0.2), (0.2, 2.8)
    res = search_funnel(tri, s, g, tri.locate(s), tri.locate(g))
    assert res is not None
    for (lx, ly), (rx, ry) in channel_portals(tri, res.channel):
        # Walking from the bottom-right towards the top-left, the inner corner (1, 1) is always
        # on the right-hand side of each portal (or is the right end itself).
        cross = (lx - rx) * (1.0 - ry) - (ly - ry) * (1.0 - rx)
        assert cross <= 1e-12


def test_centroid_path_stays_in_the_channel_and_is_longer() -> None:
    tri = triangulate(L_SHAPE)
    s, g = (2.8, 0.2), (0.2, 2.8)
    c = search_centroid(tri, s, g, tri.locate(s), tri.locate(g))
    f = search_funnel(tri, s, g, tri.locate(s), tri.locate(g))
    assert c is not None
    assert f is not None
    union = shapely.buffer(
        shapely.union_all(shapely.polygons(tri.points[tri.triangles[c.channel]])), 1e-9
    )
    assert union.covers(shapely.LineString(c.waypoints))
    assert c.length == pytest.approx(polyline_length(c.waypoints))
    assert f.length <= c.length


def test_disconnected_regions_have_no_path() -> None:
    two = shapely.MultiPolygon([shapely.box(0, 0, 1, 1), shapely.box(2, 0, 3, 1)])
    tri = triangulate(two)
    s, g = (0.5, 0.5), (2.5, 0.5)
    assert search_funnel(tri, s, g, tri.locate(s), tri.locate(g)) is None
    assert search_centroid(tri, s, g, tri.locate(s), tri.locate(g)) is None


def test_start_and_goal_in_one_triangle_is_a_straight_segment() -> None:
    tri = triangulate(shapely.Polygon([(0, 0), (1, 0), (0, 1)]))
    for search in (search_funnel, search_centroid):
        res = search(tri, (0.1, 0.1), (0.3, 0.2), 0, 0)
        assert res is not None
        assert res.channel == [0]
        assert res.length == pytest.approx(np.hypot(0.2, 0.1))


@settings(max_examples=30, deadline=None)
@given(world=worlds(max_obstacles=8), certify=st.booleans())
def test_native_funnel_search_matches_the_python_search(world: World, certify: bool) -> None:
    from hierplan.planning import build_cspace, native

    if not native.available():
        pytest.skip("native planning kernels not built")
    cs = build_cspace(world.field_size, world.obstacles, world.robot.radius)
    if cs.free.is_empty:
        return
    tri = triangulate(cs.free)
    s, g = (world.start[0], world.start[1]), world.goal
    ts, tg = tri.locate(s), tri.locate(g)
    if ts < 0 or tg < 0:
        return
    py = search_funnel(tri, s, g, ts, tg, certify=certify, backend="python")
    nat = search_funnel(tri, s, g, ts, tg, certify=certify, backend="native")
    if py is None or nat is None:
        assert py is None
        assert nat is None
        return
    # The same search decision for decision: same expansions; same length to round-off.
    assert nat.expanded == py.expanded
    assert nat.length == pytest.approx(py.length, rel=1e-12, abs=1e-12)
    assert nat.channel[0] == ts
    assert nat.channel[-1] == tg
    assert np.allclose(nat.waypoints[[0, -1]], [s, g])


def test_unknown_search_backend_is_rejected() -> None:
    from hierplan.planning import PlanningError

    tri = triangulate(L_SHAPE)
    with pytest.raises(PlanningError, match="unknown backend"):
        search_funnel(tri, (2.5, 0.5), (0.5, 2.5), 0, 1, backend="cobol")
