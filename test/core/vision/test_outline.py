"""Outline geometry: convex pieces of simple polygons, fitted lines and the blur table."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Polygon

from hierplan.vision.outline import blur_from_step, convex_pieces, refine_loop, signed_area

L_SHAPE = np.array([[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]], dtype=float)
U_SHAPE = np.array([[0, 0], [5, 0], [5, 4], [4, 4], [4, 1], [1, 1], [1, 4], [0, 4]], dtype=float)


def _convex(piece: np.ndarray) -> bool:
    e = np.roll(piece, -1, axis=0) - piece
    f = np.roll(e, -1, axis=0)
    return bool(np.all(e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0] >= -1e-9))


@pytest.mark.parametrize(("shape", "most"), [(L_SHAPE, 2), (U_SHAPE, 4), (U_SHAPE[::-1], 4)])
def test_convex_pieces_cover_the_polygon_exactly(shape: np.ndarray, most: int) -> None:
    pieces = convex_pieces(shape)
    assert 2 <= len(pieces) <= most
    union = Polygon()
    for p in pieces:
        assert signed_area(p) > 0
        assert _convex(p)
        union = union.union(Polygon(p))
    whole = Polygon(shape)
    assert union.symmetric_difference(whole).area < 1e-9
    assert sum(Polygon(p).area for p in pieces) == pytest.approx(whole.area)


def test_a_convex_polygon_is_one_piece() -> None:
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    (piece,) = convex_pieces(square[::-1])
    assert signed_area(piece) == pytest.approx(1.0)


def _loop(vertices: np.ndarray, step: float, rng: np.random.Generator, noise: float) -> np.ndarray:
    """Points every ``step`` along the closed polygon ``vertices`` with normal noise."""
    out = []
    for a, b in zip(vertices, np.roll(vertices, -1, axis=0), strict=True):
        n = max(int(math.dist(a, b) / step), 1)
        t = np.arange(n)[:, None] / n
        out.append(a + t * (b - a))
    pts = np.concatenate(out)
    return pts + rng.normal(0.0, noise, pts.shape)


def test_refine_loop_restores_the_corners_of_a_clean_square() -> None:
    """Mid-level points of a sharp square (no blur): the fitted polygon is the square, grown
    by at most the stated pushes."""
    square = np.array([[0, 0], [20, 0], [20, 20], [0, 20]], dtype=float)
    poly = refine_loop(_loop(square, 0.5, np.random.default_rng(0), 0.02), blur_px=0.5)
    assert poly is not None
    got = Polygon(poly)
    assert got.contains(Polygon(square).buffer(-1e-6))
    assert got.area < Polygon(square).buffer(0.3, join_style="mitre").area


def test_refine_loop_extends_a_blunted_wedge_to_where_its_edges_meet() -> None:
    """A 25-degree wedge whose last 3 px are missing from the points (blur ate them): the
    outline reaches the apex."""
    a = math.radians(25)
    apex = np.array([0.0, 0.0])
    left = np.array([30 * math.cos(a / 2), 30 * math.sin(a / 2)])
    right = np.array([30 * math.cos(a / 2), -30 * math.sin(a / 2)])
    pts = _loop(np.array([apex, right, left]), 0.4, np.random.default_rng(1), 0.02)
    pts = pts[pts[:, 0] > 3.0 * math.cos(a / 2)]  # the tip's points are gone
    poly = refine_loop(pts, blur_px=1.0)
    assert poly is not None
    assert Polygon(poly).buffer(1e-6).contains(Polygon([apex, right, left]).buffer(-1e-6))
    from shapely.geometry import Point

    assert Polygon(poly).exterior.distance(Point(apex)) < 1.5


@pytest.mark.parametrize("sigma", [0.4, 0.76, 1.0, 1.6])
def test_blur_from_step_inverts_the_mean_step(sigma: float) -> None:
    from scipy.special import ndtr

    t = (np.arange(1000) + 0.5) / 1000
    step = float(np.mean(ndtr((1 - t) / sigma) - ndtr(-t / sigma)))
    assert blur_from_step(step) == pytest.approx(sigma, rel=0.01)
