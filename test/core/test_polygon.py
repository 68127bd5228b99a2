"""Convex polygons: validation, orientation, half-plane form and distances."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hierplan.geometry import ConvexPolygon, PolygonError, is_convex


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
    assert p.area == pytest.approx(hull.volume, rel=1e-9)
    for q in arr:
        assert p.contains(q, tol=1e-7)
