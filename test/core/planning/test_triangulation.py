"""Triangulation: covers the free region exactly, never crosses an obstacle, adjacency is right."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings

from hierplan.planning import TriangulationError, build_cspace, triangulate
from hierplan.world import World, load_world
from test.core.planning.conftest import worlds


def _check(
    tri_free: shapely.Geometry, holes: shapely.Geometry, tile: bool, backend: str = "auto"
) -> None:
    tri = triangulate(tri_free, tile=tile, backend=backend)
    polys = shapely.polygons(tri.points[tri.triangles])
    # Exact cover: same area, all inside the region.
    assert tri.areas.sum() == pytest.approx(tri_free.area, rel=1e-9)
    assert np.all(shapely.covers(shapely.buffer(tri_free, 1e-9), polys))
    if not holes.is_empty:
        # Up to slivers of the 1e-9 m snap-rounding grid's width.
        crossing = shapely.area(shapely.intersection(polys, holes))
        assert np.all(crossing <= 1e-8 * shapely.length(polys))
    # Counter-clockwise triangles; symmetric adjacency through a shared edge.
    P = tri.points[tri.triangles]
    cross = (P[:, 1, 0] - P[:, 0, 0]) * (P[:, 2, 1] - P[:, 0, 1]) - (P[:, 1, 1] - P[:, 0, 1]) * (
        P[:, 2, 0] - P[:, 0, 0]
    )
    assert np.all(cross > 0)
    for t in range(len(tri)):
        for k in range(3):
            u = tri.neighbors[t, k]
            if u < 0:
                continue
            assert t in tri.neighbors[u]
            edge = {int(tri.triangles[t, k]), int(tri.triangles[t, (k + 1) % 3])}
            assert edge <= set(tri.triangles[u].tolist())


@settings(max_examples=25)
@given(world=worlds())
def test_triangles_cover_free_space_and_avoid_grown_obstacles(world: World) -> None:
    cs = build_cspace(world.field_size, world.obstacles, world.robot.radius)
    if cs.free.is_empty:
        return
    _check(cs.free, cs.obstacles_union, tile=False)


@settings(max_examples=25)
@given(world=worlds())
def test_both_backends_give_a_valid_mesh_of_the_same_region(world: World) -> None:
    cs = build_cspace(world.field_size, world.obstacles, world.robot.radius)
    if cs.free.is_empty:
        return
    for backend in ("triangle", "geos"):
        _check(cs.free, cs.obstacles_union, tile=False, backend=backend)
    a = triangulate(cs.free, backend="triangle")
    b = triangulate(cs.free, backend="geos")
    # Both triangulate the region's own vertices (no Steiner points): same count (Euler).
    assert len(a) == len(b)


def test_triangle_backend_keeps_a_component_nested_in_a_hole() -> None:
    # A ring of free space around a square hole, with an island of free space inside the hole:
    # the hole's point must not be placed on the island (Triangle would eat it).
    outer = shapely.box(0, 0, 10, 10)
    ring = shapely.Polygon(outer.exterior, [shapely.box(2, 2, 8, 8).exterior])
    island = shapely.box(4, 4, 6, 6)
    free = shapely.MultiPolygon([ring, island])
    tri = triangulate(free, backend="triangle")
    assert tri.areas.sum() == pytest.approx(free.area, rel=1e-12)
    assert tri.locate((5.0, 5.0)) >= 0
    assert tri.locate((3.0, 3.0)) < 0
    _check(
        free, shapely.difference(shapely.box(2, 2, 8, 8), island), tile=False, backend="triangle"
    )


def test_unknown_backend_is_rejected() -> None:
    with pytest.raises(TriangulationError, match="unknown triangulation backend"):
        triangulate(shapely.box(0, 0, 1, 1), backend="delaunator")


def test_tiled_triangulation_is_one_connected_mesh() -> None:
    rng = np.random.default_rng(3)
    from hierplan.geometry import ConvexPolygon

    centres = rng.uniform(0.5, 9.5, (150, 2))
    obs = [
        ConvexPolygon.from_vertices(c + 0.12 * np.array([[1, 0], [0, 1], [-1, 0], [0, -1]]))
        for c in centres
    ]
    cs = build_cspace((10.0, 10.0), obs, 0.05)
    tri = triangulate(cs.free, tile=True)
    assert tri.tiles > 1
    _check(cs.free, cs.obstacles_union, tile=True)
    # Adjacency crosses the tile lines: the mesh has as many components as the free region.
    seen = {0}
    stack = [0]
    while stack:
        t = stack.pop()
        for u in tri.neighbors[t]:
            if u >= 0 and int(u) not in seen:
                seen.add(int(u))
                stack.append(int(u))
    comp = shapely.get_parts(cs.free)
    if len(comp) == 1:
        assert len(seen) == len(tri)


def test_locate_finds_the_containing_triangle() -> None:
    w = load_world("paper_known")
    cs = build_cspace(w.field_size, w.obstacles, w.robot.radius)
    tri = triangulate(cs.free)
    t = tri.locate(w.start[:2])
    assert t >= 0
    assert shapely.Polygon(tri.corners(t)).buffer(1e-9).contains(shapely.Point(w.start[:2]))
    assert tri.locate((1.9, 1.45)) == -1  # inside an obstacle


def test_empty_region_gives_no_triangles() -> None:
    tri = triangulate(shapely.Polygon())
    assert len(tri) == 0
    assert tri.locate((0.0, 0.0)) == -1


def test_non_polygonal_region_is_rejected() -> None:
    with pytest.raises(TriangulationError, match="Polygon or MultiPolygon"):
        triangulate(shapely.LineString([(0, 0), (1, 1)]))


def test_invalid_region_is_rejected() -> None:
    bowtie = shapely.Polygon([(0, 0), (1, 1), (1, 0), (0, 1)])
    with pytest.raises(TriangulationError, match="not a valid polygon"):
        triangulate(bowtie)


@settings(max_examples=30)
@given(world=worlds())
def test_the_array_fed_triangulation_matches_the_region_one(world: World) -> None:
    from hierplan.planning.known import _triangulate_cspace

    cs = build_cspace(world.field_size, world.obstacles, world.robot.radius)
    if cs.free.is_empty or cs.shell is None:
        return
    tri = _triangulate_cspace(cs)
    ref = triangulate(cs.free, backend="geos")
    assert len(tri) == len(ref)
    assert tri.areas.sum() == pytest.approx(cs.free.area, rel=1e-9)
    polys = shapely.polygons(tri.points[tri.triangles])
    assert np.all(shapely.covers(shapely.buffer(cs.free, 1e-9), polys))
    for t in range(len(tri)):
        for k in range(3):
            u = tri.neighbors[t, k]
            if u >= 0:
                edge = {int(tri.triangles[t, k]), int(tri.triangles[t, (k + 1) % 3])}
                assert edge <= set(tri.triangles[u].tolist())
