"""Convex polygons, stored counter-clockwise, with their half-plane form ``A x <= b``.

Coordinates are metres in the ``map`` frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hierplan.geometry.errors import PolygonError

__all__ = [
    "ConvexPolygon",
    "area_centroid",
    "edge_distances",
    "halfplanes",
    "is_convex",
    "signed_area",
    "vertex_loop",
]

FloatArray = NDArray[np.float64]

#: Relative tolerance for collinearity and convexity tests (scaled by the polygon size).
_REL_TOL = 1e-9


def vertex_loop(vertices: ArrayLike) -> FloatArray:
    """``vertices`` as an (n, 2) array of metres, the closing repeat of the first vertex
    dropped, checked for what every polygon needs.

    Raises:
        PolygonError: not numbers, not [x, y] pairs, fewer than 3 vertices, a non-finite
            coordinate, or zero area.
    """
    try:
        v = np.array(vertices, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise PolygonError(f"vertices are not numbers: {exc}") from exc
    if v.ndim != 2 or v.shape[1] != 2:
        raise PolygonError(f"vertices must be a list of [x, y] pairs, got shape {v.shape}")
    if v.shape[0] < 3:
        raise PolygonError(f"a polygon needs at least 3 vertices, got {v.shape[0]}")
    if not np.all(np.isfinite(v)):
        raise PolygonError("a vertex coordinate is NaN or infinite")
    if v.shape[0] > 3 and np.allclose(v[0], v[-1]):
        v = v[:-1]  # closed loop given explicitly
    scale = float(np.ptp(v, axis=0).max())
    if scale <= 0.0 or abs(signed_area(v)) <= _REL_TOL * scale * scale:
        raise PolygonError(
            "the polygon has zero area (collinear, repeated or self-intersecting vertices)"
        )
    return v


def edge_distances(points: FloatArray, vertices: FloatArray) -> FloatArray:
    """The Euclidean distance (m) of each of ``points`` (k x 2) to the nearest edge segment of
    the closed loop ``vertices`` (n x 2)."""
    e = np.roll(vertices, -1, axis=0) - vertices
    rel = points[:, None, :] - vertices[None, :, :]
    t = np.clip(np.einsum("pij,ij->pi", rel, e) / np.einsum("ij,ij->i", e, e), 0.0, 1.0)
    off = rel - t[:, :, None] * e[None, :, :]
    out: FloatArray = np.hypot(off[:, :, 0], off[:, :, 1]).min(axis=1)
    return out


def signed_area(vertices: ArrayLike) -> float:
    """Return the signed area (m^2) of a simple polygon: positive when counter-clockwise."""
    v = np.asarray(vertices, dtype=np.float64)
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def area_centroid(vertices: ArrayLike) -> FloatArray:
    """Return the area centroid (m) of a simple polygon's vertex loop (either orientation)."""
    v = np.asarray(vertices, dtype=np.float64)
    x, y = v[:, 0], v[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    a = 0.5 * c.sum()
    return np.array([((x + xn) * c).sum() / (6 * a), ((y + yn) * c).sum() / (6 * a)])


def _turns(v: FloatArray) -> FloatArray:
    """Cross products of consecutive edges; all >= 0 for a convex counter-clockwise polygon."""
    e = np.roll(v, -1, axis=0) - v
    en = np.roll(e, -1, axis=0)
    return np.asarray(e[:, 0] * en[:, 1] - e[:, 1] * en[:, 0], dtype=np.float64)


def is_convex(vertices: ArrayLike) -> bool:
    """Whether the vertex loop (either orientation) is a simple, strictly positive-area convex polygon.

    Collinear vertices are tolerated. A loop that winds around more than once (a star) is
    rejected even though all its turns have one sign.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[0] < 3 or v.shape[1] != 2 or not np.all(np.isfinite(v)):
        return False
    area = signed_area(v)
    scale = float(np.ptp(v, axis=0).max())
    if scale <= 0.0 or abs(area) <= _REL_TOL * scale * scale:
        return False
    if area < 0:
        v = v[::-1]
    t = _turns(v)
    if np.any(t < -_REL_TOL * scale * scale):
        return False
    # Total turning must be exactly one revolution: reject self-overlapping loops.
    e = np.roll(v, -1, axis=0) - v
    e = e[np.hypot(e[:, 0], e[:, 1]) > _REL_TOL * scale]
    ang = np.arctan2(e[:, 1], e[:, 0])
    d = np.mod(np.diff(np.concatenate([ang, ang[:1]])) + np.pi, 2 * np.pi) - np.pi
    return bool(abs(float(d.sum()) - 2 * np.pi) < 1e-6)


def halfplanes(ccw_vertices: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Half-plane form of a convex counter-clockwise polygon.

    Returns ``(A, b)`` with one row per edge, each row of ``A`` a unit outward normal, so that
    ``A @ p - b`` is the signed distance (m) of ``p`` beyond each edge line; ``p`` is inside iff
    ``A @ p <= b`` holds row-wise.
    """
    v = np.asarray(ccw_vertices, dtype=np.float64)
    e = np.roll(v, -1, axis=0) - v
    n = np.column_stack([e[:, 1], -e[:, 0]])
    norm = np.hypot(n[:, 0], n[:, 1])
    keep = norm > 0
    A = n[keep] / norm[keep, None]
    b = np.einsum("ij,ij->i", A, v[keep])
    return A, b


def clip_halfplane(poly: FloatArray, n: FloatArray, c: float) -> FloatArray:
    """The convex polygon ``poly`` (k x 2, ccw) cut by the half-plane ``n . x <= c`` (k' x 2;
    0 x 2 when it lies wholly outside)."""
    s = poly @ n - c
    if np.all(s <= 0.0):
        return poly
    if np.all(s > 0.0):
        return np.zeros((0, 2))
    out: list[FloatArray] = []
    k = poly.shape[0]
    for i in range(k):
        j = (i + 1) % k
        if s[i] <= 0.0:
            out.append(poly[i])
        if (s[i] <= 0.0) != (s[j] <= 0.0):
            out.append(poly[i] + s[i] / (s[i] - s[j]) * (poly[j] - poly[i]))
    return np.array(out).reshape(-1, 2)


def _drop_collinear(v: FloatArray) -> FloatArray:
    scale = float(np.ptp(v, axis=0).max())
    # Remove repeated vertices first, then vertices whose two edges are collinear.
    d = np.hypot(*(np.roll(v, -1, axis=0) - v).T)
    v = v[d > _REL_TOL * scale]
    while v.shape[0] > 3:
        t = _turns(v)
        # _turns[i] is the turn at vertex i+1
        flat = np.abs(t) <= _REL_TOL * scale * scale
        if not flat.any():
            break
        i = int(np.argmax(flat))
        v = np.delete(v, (i + 1) % v.shape[0], axis=0)
    return v


@dataclass(frozen=True)
class ConvexPolygon:
    """A convex polygon with counter-clockwise ``vertices`` (n x 2, metres) and ``A x <= b``.

    Build one with :meth:`from_vertices`, which validates and normalises the input.
    """

    vertices: FloatArray
    A: FloatArray = field(repr=False)
    b: FloatArray = field(repr=False)

    @classmethod
    def from_vertices(cls, vertices: ArrayLike | Sequence[Sequence[float]]) -> ConvexPolygon:
        """Validate a vertex loop in either orientation and return it counter-clockwise.

        Raises:
            PolygonError: fewer than 3 vertices, a non-finite coordinate, zero area, a
                self-intersecting or a non-convex loop.
        """
        v = vertex_loop(vertices)
        if not is_convex(v):
            raise PolygonError("the polygon is not convex or is self-intersecting")
        if signed_area(v) < 0:
            v = v[::-1].copy()
        v = _drop_collinear(v)
        A, b = halfplanes(v)
        return cls(vertices=v, A=A, b=b)

    @property
    def area(self) -> float:
        """Area in m^2 (positive)."""
        return signed_area(self.vertices)

    @cached_property
    def centroid(self) -> FloatArray:
        """Area centroid (m; computed once per polygon: the polygon is immutable)."""
        out = area_centroid(self.vertices)
        out.setflags(write=False)  # shared by every caller
        return out

    def contains(self, point: ArrayLike, tol: float = 1e-9) -> bool:
        """Whether ``point`` (m) lies inside or within ``tol`` metres of the boundary."""
        p = np.asarray(point, dtype=np.float64)
        return bool(np.all(self.A @ p <= self.b + tol))

    def translated(self, dx: float, dy: float) -> ConvexPolygon:
        """The polygon moved by (``dx``, ``dy``) m: same shape and vertex order, ``A`` shared,
        ``b`` shifted (no re-validation; a translate of a valid polygon is valid)."""
        if dx == 0.0 and dy == 0.0:
            return self
        v = self.vertices + np.array([dx, dy])
        b = self.b + self.A @ np.array([dx, dy])
        return ConvexPolygon(vertices=v, A=self.A, b=b)

    def intersection(self, other: ConvexPolygon) -> FloatArray:
        """The vertices (k x 2, counter-clockwise; k = 0 when they do not overlap in an area)
        of ``self ∩ other``, by clipping ``self`` with each half-plane of ``other``.

        Two convex polygons meet in a convex polygon, so clipping is exact up to rounding and
        has no degenerate cases to get wrong. (GEOS's general overlay has been seen to return
        a MULTIPOINT for two valid, clearly overlapping quadrilaterals that share a nearly
        vertical edge to within 1e-16 m; the feasible sets the planners chain together share
        such edges all the time.)
        """
        poly = self.vertices
        for a, b in zip(other.A, other.b, strict=True):
            s = poly @ a - b
            if np.all(s <= 0.0):
                continue
            if np.all(s >= 0.0):
                return np.empty((0, 2))
            out: list[FloatArray] = []
            n = poly.shape[0]
            for j in range(n):
                k = (j + 1) % n
                sp, sq = s[j], s[k]
                if sp <= 0.0:
                    out.append(poly[j])
                if (sp < 0.0 < sq) or (sq < 0.0 < sp):
                    out.append(poly[j] + (sp / (sp - sq)) * (poly[k] - poly[j]))
            if len(out) < 3:
                return np.empty((0, 2))
            poly = np.array(out)
        return poly

    def overlap_area(self, other: ConvexPolygon) -> float:
        """Area (m^2) of ``self ∩ other`` (0 when they only touch or are apart)."""
        v = self.intersection(other)
        return max(0.0, signed_area(v)) if v.shape[0] >= 3 else 0.0

    @cached_property
    def _edges(self) -> tuple[tuple[float, float, float, float, float, float, float], ...]:
        """Per edge, as Python floats: start (x, y), direction (dx, dy), 1 / |d|^2, and the
        half-plane row (a_x, a_y, b) of that edge (computed once: the polygon is immutable)."""
        v = self.vertices.tolist()
        n = len(v)
        out = []
        for j in range(n):
            (x0, y0), (x1, y1) = v[j], v[(j + 1) % n]
            dx, dy = x1 - x0, y1 - y0
            out.append((x0, y0, dx, dy, 1.0 / (dx * dx + dy * dy)))
        rows = [(float(a[0]), float(a[1]), float(c)) for a, c in zip(self.A, self.b, strict=True)]
        return tuple((*e, *r) for e, r in zip(out, rows, strict=True))  # type: ignore[misc]

    def margin(self, point: ArrayLike) -> float:
        """Signed distance (m) from ``point`` to the boundary: positive inside (exact for convex).

        One point at a time in plain floats: called per physics step and per set in loops,
        where NumPy's per-call overhead dominated."""
        px, py = (float(c) for c in np.asarray(point, dtype=np.float64).reshape(2))
        edges = self._edges
        inside = min(c - ax * px - ay * py for *_, ax, ay, c in edges)
        if inside >= 0.0:
            return inside
        best = math.inf
        for x0, y0, dx, dy, inv, *_ in edges:
            rx, ry = px - x0, py - y0
            t = min(max((rx * dx + ry * dy) * inv, 0.0), 1.0)
            ox, oy = rx - t * dx, ry - t * dy
            best = min(best, ox * ox + oy * oy)
        return -math.sqrt(best)

    def margins(self, points: ArrayLike) -> FloatArray:
        """:meth:`margin` of each of ``points`` (k x 2, m), vectorised: the depth inside (> 0),
        or minus the Euclidean distance to the nearest edge segment outside."""
        q = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        inside = (self.b[None, :] - q @ self.A.T).min(axis=1)
        d = edge_distances(q, self.vertices)
        out: FloatArray = np.where(inside >= 0.0, inside, -d)
        return out
