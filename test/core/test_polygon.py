"""Convex polygons: validation, orientation, half-plane form and distances."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hierplan.geometry import ConvexPolygon, PolygonError, is_convex, signed_area
from hierplan.geometry.polygon import _REL_TOL


def test_half_planes_describe_the_polygon() -> None:
    p = ConvexPolygon.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1]])
    assert p.area == pytest.approx(2.0)
    assert p.contains([1.0, 0.5])
    assert not p.contains([2.1, 0.5])
    assert p.margin([1.0, 0.5]) == pytest.approx(0.5)
    assert p.margin([3.0, 0.5]) == pytest.approx(-1.0)
    assert p.margin([3.0, 2.0]) == pytest.approx(-np.sqrt(2))
    assert np.allclose(np.linalg.norm(p.A, axis=1), 1.0)


def test_collinear_and_repeated_vertices_are_dropped() -> None:
    p = ConvexPolygon.from_vertices([[0, 0], [1, 0], [2, 0], [2, 2], [2, 2], [0, 2], [0, 0]])
    assert len(p.vertices) == 4


@pytest.mark.parametrize(
    "verts",
    [
        [[0, 0], [1, 0]],
        [[0, 0], [1, 0], [np.nan, 1]],
        [[0, 0], [1, 0], [2, 0]],
        [[0, 0], [2, 0], [1, 0.2], [1, 2]],
    ],
)
def test_bad_polygons_raise(verts: list[list[float]]) -> None:
    with pytest.raises(PolygonError):
        ConvexPolygon.from_vertices(verts)


@given(
    st.lists(
        st.tuples(st.floats(-10, 10, allow_nan=False), st.floats(-10, 10, allow_nan=False)),
        min_size=3,
        max_size=30,
    )
)
def test_hull_of_random_points_is_convex_and_contains_them(pts: list[tuple[float, float]]) -> None:
    from scipy.spatial import ConvexHull, QhullError

    arr = np.array(pts)
    try:
        hull = ConvexHull(arr)
    except (QhullError, ValueError):
        return
    if hull.volume < 1e-6:
        return
    verts = arr[hull.vertices][::-1]  # clockwise on purpose
    assert is_convex(verts)
    p = ConvexPolygon.from_vertices(verts)
    # from_vertices drops (nearly) repeated and collinear vertices within a relative tolerance:
    # each such drop changes the area by at most _REL_TOL * scale^2.
    scale = float(np.ptp(verts, axis=0).max())
    assert p.area == pytest.approx(hull.volume, rel=1e-9, abs=_REL_TOL * scale**2 * len(verts))
    for q in arr:
        assert p.contains(q, tol=1e-7)


#: Two feasible sets from a planner run that share a nearly vertical edge to within 1e-16 m:
#: GEOS 3.14's overlay returned a MULTIPOINT for their intersection.
_SHARED_EDGE = (
    [
        [0.3074240134684707, 0.8695496904760593],
        [0.30742401346847076, 0.18088242165249535],
        [1.0416516755403438, 0.38694680228287787],
        [0.8693746993466989, 1.6430084547152268],
    ],
    [
        [0.3074240134684707, 0.8695496904760591],
        [0.30742401346847076, 0.1808824216524953],
        [1.110943397533994, 0.40639384372931725],
        [0.7511995467429616, 1.4803543112225208],
    ],
)


def test_intersection_of_sets_sharing_an_edge() -> None:
    a, b = (ConvexPolygon.from_vertices(v) for v in _SHARED_EDGE)
    # Reference: GEOS with snap rounding to 1e-12 m (the plain overlay fails on this pair).
    shapely = pytest.importorskip("shapely")
    ref = shapely.intersection(
        shapely.Polygon(a.vertices), shapely.Polygon(b.vertices), grid_size=1e-12
    )
    assert a.overlap_area(b) == pytest.approx(ref.area, rel=1e-9)
    assert b.overlap_area(a) == pytest.approx(ref.area, rel=1e-9)
    assert is_convex(a.intersection(b))


def test_intersection_of_apart_and_touching_polygons_is_empty() -> None:
    square = ConvexPolygon.from_vertices([[0, 0], [1, 0], [1, 1], [0, 1]])
    apart = ConvexPolygon.from_vertices([[2, 0], [3, 0], [3, 1]])
    touching = ConvexPolygon.from_vertices([[1, 0], [2, 0], [2, 1], [1, 1]])
    assert square.intersection(apart).shape == (0, 2)
    assert square.overlap_area(apart) == 0.0
    assert square.overlap_area(touching) == 0.0
    inner = ConvexPolygon.from_vertices([[0.25, 0.25], [0.75, 0.25], [0.5, 0.75]])
    assert square.overlap_area(inner) == pytest.approx(inner.area)
    assert inner.overlap_area(square) == pytest.approx(inner.area)


@given(
    st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=3, max_size=12),
    st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=3, max_size=12),
)
def test_intersection_area_matches_geos_on_random_hulls(
    pa: list[tuple[float, float]], pb: list[tuple[float, float]]
) -> None:
    shapely = pytest.importorskip("shapely")
    ha = shapely.MultiPoint(pa).convex_hull
    hb = shapely.MultiPoint(pb).convex_hull
    if ha.geom_type != "Polygon" or hb.geom_type != "Polygon" or min(ha.area, hb.area) < 1e-6:
        return
    try:
        a = ConvexPolygon.from_vertices(np.array(ha.exterior.coords)[:-1])
        b = ConvexPolygon.from_vertices(np.array(hb.exterior.coords)[:-1])
    except PolygonError:
        return
    ref = shapely.intersection(ha, hb, grid_size=1e-12).area
    assert a.overlap_area(b) == pytest.approx(ref, abs=1e-9)


def test_margins_is_margin_vectorised() -> None:
    """``margins`` gives each point's ``margin``: the depth inside, minus the distance to the
    nearest edge segment outside (so also at the corners, where the half-planes alone are not
    the distance)."""
    poly = ConvexPolygon.from_vertices(
        [(0.0, 0.0), (2.0, 0.0), (2.5, 1.0), (1.0, 2.0), (-0.5, 1.0)]
    )
    rng = np.random.default_rng(3)
    pts = rng.uniform(-2.0, 4.0, size=(500, 2))
    got = poly.margins(pts)
    assert got.shape == (500,)
    np.testing.assert_allclose(got, [poly.margin(p) for p in pts], rtol=0, atol=1e-12)
    assert (got > 0).any()
    assert (got < 0).any()
    assert poly.margins([(3.5, 1.0)])[0] == pytest.approx(-1.0)  # beyond the vertex (2.5, 1)
    assert poly.margins(np.empty((0, 2))).shape == (0,)


def test_clip_halfplane() -> None:
    """Cutting a convex polygon by a half-plane: unchanged when inside, empty when outside,
    otherwise the polygon's part on the inner side."""
    from hierplan.geometry import clip_halfplane

    sq = ConvexPolygon.from_vertices([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]).vertices
    n = np.array([1.0, 1.0]) / np.sqrt(2.0)
    assert np.array_equal(clip_halfplane(sq, n, 5.0), sq)
    assert clip_halfplane(sq, n, -1.0).shape == (0, 2)
    half = clip_halfplane(sq, n, float(n @ (0.5, 0.5)))
    cut = ConvexPolygon.from_vertices(half)
    assert cut.area == pytest.approx(0.5)
    # Touching in a corner only: no area left (possibly repeated corner points).
    touch = clip_halfplane(sq, n, 0.0)
    assert abs(signed_area(touch)) < 1e-15
