"""Simple polygons: convex within a tolerance is kept whole, concave is cut into convex pieces
whose union is exactly the outline; crossing, NaN and degenerate loops are refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import example, given, settings
from hypothesis import strategies as st

from hierplan.geometry import CONVEX_TOLERANCE, PolygonError, SimplePolygon, is_convex

U_SHAPE = [[0, 0], [3, 0], [3, 2], [2, 2], [2, 1], [1, 1], [1, 2], [0, 2]]
L_SHAPE = [[0, 0], [2, 0], [2, 0.5], [0.5, 0.5], [0.5, 2], [0, 2]]
COMB = [[0, 0], [5, 0], [5, 2], [4, 2], [4, 1], [3, 1], [3, 2], [2, 2], [2, 1], [1, 1], [1, 2],
        [0, 2]]  # fmt: skip


def assert_exact_cover(poly: SimplePolygon, given: list[list[float]]) -> None:
    """The pieces are convex, do not overlap and their union is the given outline (up to the
    nanometre slivers of dropped near-collinear vertices)."""
    outline = shapely.Polygon(given)
    union = shapely.union_all([shapely.Polygon(p.vertices) for p in poly.pieces])
    assert union.buffer(1e-8).covers(outline)
    assert outline.buffer(1e-8).covers(union)
    area = sum(p.area for p in poly.pieces)
    assert area == pytest.approx(outline.area, rel=1e-9, abs=1e-8 * outline.length)
    assert all(is_convex(p.vertices) for p in poly.pieces)


@pytest.mark.parametrize(("verts", "most"), [(U_SHAPE, 3), (L_SHAPE, 2), (COMB, 5)])
def test_concave_outlines_are_cut_into_few_convex_pieces(
    verts: list[list[float]], most: int
) -> None:
    poly = SimplePolygon.from_vertices(verts)
    assert not poly.convex
    assert 2 <= len(poly.pieces) <= most
    assert_exact_cover(poly, verts)
    assert poly.area == pytest.approx(shapely.Polygon(verts).area)


def test_clockwise_input_is_kept_counter_clockwise() -> None:
    poly = SimplePolygon.from_vertices(U_SHAPE[::-1])
    assert poly.area > 0
    assert_exact_cover(poly, U_SHAPE)


def test_a_vertex_a_hair_inside_the_hull_is_taken_as_convex() -> None:
    # One vertex 0.04 mm inside the hull: rounding, not a notch.
    square = [[0, 0], [1, 0], [1, 1], [0.5, 1 - 4e-5], [0, 1]]
    poly = SimplePolygon.from_vertices(square)
    assert poly.convex
    assert poly.area == pytest.approx(1.0)  # the hull: larger by at most the tolerance
    assert CONVEX_TOLERANCE > 4e-5


def test_a_notch_deeper_than_the_tolerance_is_kept() -> None:
    notched = [[0, 0], [1, 0], [1, 1], [0.5, 1 - 3 * CONVEX_TOLERANCE], [0, 1]]
    poly = SimplePolygon.from_vertices(notched)
    assert not poly.convex
    assert_exact_cover(poly, notched)


def test_margin_is_the_exact_signed_distance_to_the_outline() -> None:
    poly = SimplePolygon.from_vertices(U_SHAPE)
    outline = shapely.Polygon(U_SHAPE)
    rng = np.random.default_rng(3)
    pts = rng.uniform([-1, -1], [4, 3], size=(400, 2))
    got = poly.margins(pts)
    for p, m in zip(pts, got, strict=True):
        d = outline.exterior.distance(shapely.Point(p))
        assert m == pytest.approx(d if outline.covers(shapely.Point(p)) else -d, abs=1e-12)
        assert poly.margin(p) == pytest.approx(m, abs=1e-12)
    # Inside the U's notch the point is outside the obstacle, half a metre from both arms.
    assert poly.margin((1.5, 1.5)) == pytest.approx(-0.5)
    assert not poly.contains((1.5, 1.5))
    assert poly.contains((0.5, 1.5))


@pytest.mark.parametrize(
    ("verts", "match"),
    [
        ([[0, 0], [1, 1], [1, 0], [0, 1]], "self-intersecting"),  # bow tie
        ([[0, 0], [2, 0], [2, 2], [1, -1], [0, 2]], "self-intersecting"),
        ([[0, 0], [2, 0], [2, 1], [1, 0], [0, 1]], "self-intersecting"),  # touches itself
        ([[0, 0], [1, 0], [math.nan, 1]], "NaN"),
        ([[0, 0], [1, 1], [2, 2]], "zero area"),
        ([[0, 0], [1, 0]], "at least 3"),
        ([[0, 0, 0], [1, 0, 0], [1, 1, 0]], r"\[x, y\] pairs"),
    ],
)
def test_bad_loops_are_refused(verts: list[list[float]], match: str) -> None:
    with pytest.raises(PolygonError, match=match):
        SimplePolygon.from_vertices(verts)


def test_a_pentagram_is_refused() -> None:
    star = [[math.cos(4 * math.pi * k / 5), math.sin(4 * math.pi * k / 5)] for k in range(5)]
    with pytest.raises(PolygonError, match="self-intersecting"):
        SimplePolygon.from_vertices(star)


@st.composite
def star_polygons(draw: st.DrawFn) -> list[list[float]]:
    """Star-shaped simple polygons about the origin (often concave), 4-24 vertices."""
    n = draw(st.integers(4, 24))
    angles = sorted(draw(st.lists(st.floats(0, 2 * math.pi, exclude_max=True), min_size=n,
                                  max_size=n, unique=True)))  # fmt: skip
    radii = draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n))
    return [[r * math.cos(a), r * math.sin(a)] for a, r in zip(angles, radii, strict=True)]


@settings(max_examples=150, deadline=None)
@given(star_polygons())
@example([[1, 0], [0.2, 0.2], [0, 1], [-0.2, 0.2], [-1, 0], [0, -0.3]])
def test_pieces_cover_any_simple_polygon_exactly(verts: list[list[float]]) -> None:
    outline = shapely.Polygon(verts)
    if not outline.is_valid or outline.area < 1e-3:
        return
    try:
        poly = SimplePolygon.from_vertices(verts)
    except PolygonError:
        return  # nearly degenerate (e.g. two vertices a hair apart): refused, not mis-cut
    if poly.convex:
        assert shapely.Polygon(poly.vertices).buffer(1e-8).covers(outline)
        assert shapely.Polygon(poly.vertices).area - outline.area <= 1e-3 * outline.length
        return
    assert_exact_cover(poly, verts)


def test_an_outline_centroid_is_its_pieces_area_weighted_centroid() -> None:
    ell = SimplePolygon.from_vertices(L_SHAPE)
    assert len(ell.pieces) > 1
    a = np.array([p.area for p in ell.pieces])
    c = np.array([p.centroid for p in ell.pieces])
    np.testing.assert_allclose(ell.centroid, (c * a[:, None]).sum(axis=0) / a.sum(), atol=1e-12)
    np.testing.assert_allclose(
        ell.translated(0.5, -1.0).centroid, ell.centroid + np.array([0.5, -1.0])
    )
