"""A way back into the configuration space for a start inside the safety margin.

The planners plan for the robot radius plus a safety margin (the radius they are given), and
tracking error can carry the robot's centre a few millimetres into that margin: outside the
configuration space although the robot itself is clear. :func:`find_way_back` picks a point
``q`` a little inside the configuration space that a straight segment from such a start reaches
through the free space of a disc between the *bare* radius (the radius less the margin) and the
start's clearance, and :func:`start_sets` builds the convex set(s) that lead the robot from the
start to ``q`` (IRIS's construction around a seed holding the start, ``q`` and the turn the
non-reversing robot needs to face the path). The known-map planner
(:func:`hierplan.planning.plan_known` with ``recovery_margin``) plans from ``q`` as usual and
puts these sets first; the unknown-map planner (:mod:`hierplan.grid.unknown_planner`) shares
the seed, region and set helpers.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
import shapely.ops
from numpy.typing import NDArray

from hierplan.geometry import ConvexPolygon, PolygonError, clip_halfplane
from hierplan.planning.cspace import CSpace, build_cspace
from hierplan.planning.errors import PlanningError
from hierplan.planning.feasible import feasible_sets_inflated

__all__ = [
    "FLAT",
    "TURN_OVERSHOOT",
    "WayBack",
    "clearance",
    "find_way_back",
    "polygonal",
    "region_around",
    "start_sets",
    "strictly_convex",
    "turn_seed",
]

Point = tuple[float, float]

#: How far (rad) past the wanted heading the turn reaches (the rhc_planner's pivot turns past
#: the heading it wants: pose latency).
TURN_OVERSHOOT = math.radians(10.0)
#: A set's vertex within this distance (m) of the chord between its neighbours counts as flat
#: (or turning the wrong way by round-off) and is dropped: well above float32 rounding of
#: coordinates of a few metres (1.2e-7 m).
FLAT = 1e-6

#: How much closer (m) than the start already is to an obstacle the way back may go (room to
#: turn), for both planners (see the unknown-map planner for why not more).
ROOM = 0.006
#: Polygonal approximation tolerance (m) of the smaller disc's C-space (at most; less when the
#: start lies closer than twice this to the smaller disc's grown obstacles).
NEAR_TOLERANCE = 0.001
#: How far (m) inside the configuration space the point back may lie, tried in this order (the
#: deepest first: room for the next set around it; less in a narrow passage).
DEPTHS = (0.01, 0.005, 0.002, 0.0005)
#: Half-side (m) of the square around the start searched for the point back.
REACH = 0.25
#: Bearings (rad, from the heading) of the rays along which a point back ahead is looked for.
BEARINGS = tuple(math.radians(a) for a in range(-80, 81, 5))
#: A point back at bearing ``b`` counts as ahead when it lies at least ``ARC * separation *
#: sin|b|`` from the start: the circular arc that leaves the start along the heading and ends
#: there then turns no tighter than ``ARC`` times a pivot on one wheel.
ARC = 1.0
#: Distances (m) from the start and number of directions of the points tried when no nearest
#: point of the configuration space is in straight reach.
_RING_RADII = (0.01, 0.02, 0.03, 0.05, 0.075, 0.1, 0.15, 0.2)
_RING_DIRECTIONS = 32
#: The turn faces the path point this far (m) along the path from the start.
AHEAD = 0.2
#: How far (m) past the point back (or the wheel separation) the start set's square reaches.
PAST = 0.025
#: Room (m) kept around the turn when there is space for it, then less, then none.
TURN_PADS = (0.008, 0.004, 0.0)
#: Parts of the turn tried: all of it, less, the long way round (-1), none.
TURN_PARTS = (1.0, 0.75, 0.5, 0.25, -1.0, 0.0)
#: Least overlap (m^2) of the way back's last set with the plan's first.
MIN_OVERLAP = 1e-6


def clearance(
    field_size: tuple[float, float], obstacles: Sequence[ConvexPolygon], point: Point
) -> float:
    """Distance (m) from ``point`` to the nearest obstacle or the field's edge (< 0 inside an
    obstacle): what :meth:`hierplan.world.World.collisions` compares with the robot radius."""
    x, y = float(point[0]), float(point[1])
    w, h = float(field_size[0]), float(field_size[1])
    d = min(x, y, w - x, h - y)
    for ob in obstacles:
        d = min(d, -ob.margin((x, y)))
    return d


@dataclass(frozen=True)
class WayBack:
    """A way from a start outside the configuration space back into it (m, frame ``map``).

    Attributes:
        start: the start.
        point: the point back inside the configuration space (``depth_in`` m inside it).
        near: the C-space of the disc the start set is built for (radius ``near.radius``:
            the start's clearance less `ROOM`, at most the radius, at least the bare one).
        clearance: the start's exact clearance (see :func:`clearance`).
        depth: how far (m) the start lies inside the safety margin (radius - clearance; <= 0
            when only the grown obstacles' polygonal approximation holds it).
        depth_in: how far (m) ``point`` lies inside the configuration space (one of `DEPTHS`;
            0 for a point of the fallback ring).
        sets: how many of the plan's first feasible sets lead back (free for the disc of
            ``near.radius``; the planner fills this in).
    """

    start: Point
    point: Point
    near: CSpace
    clearance: float
    depth: float
    depth_in: float
    sets: int = 0

    def describe(self, margin: float) -> str:
        """One line for the plan's message and the node's status."""
        qx, qy = self.point
        where = (
            f"the start ({self.start[0]:.3f}, {self.start[1]:.3f}) is {self.depth:.4f} m inside "
            f"the {margin:.3f} m safety margin"
            if self.depth > 0.0
            else f"the start ({self.start[0]:.3f}, {self.start[1]:.3f}) is clear by the radius "
            "but inside the grown obstacles' polygonal approximation"
        )
        return (
            f"way back into the C-space: {where}; the first set is free for a "
            f"{self.near.radius:.4f} m disc and leads to ({qx:.3f}, {qy:.3f})"
        )


def _covers_segment(region: shapely.Geometry, a: Point, b: Point) -> bool:
    return bool(shapely.covers(region, shapely.LineString([a, b])))


def find_way_back(
    field_size: tuple[float, float],
    obstacles: Sequence[ConvexPolygon],
    start: Point,
    radius: float,
    recovery_margin: float,
    free: shapely.Geometry,
    tolerance: float,
    accept: Callable[[Point], bool] | None = None,
    heading: float | None = None,
    separation: float = 0.0,
) -> WayBack:
    """The way back from ``start`` (outside ``free``, the free region of the C-space of the
    disc of ``radius``) into ``free``.

    The way back runs in the C-space ``near`` of a disc of radius ``max(bare, min(radius, c) -
    ROOM)`` (``c``: the start's clearance, ``bare = radius - recovery_margin``): no closer to an
    obstacle than the robot already is, less `ROOM`, and never closer than the bare radius. Its
    end ``q`` is a point of ``free`` eroded by one of `DEPTHS` (deepest first) that the segment
    from the start reaches within ``near``'s free region (and that ``accept`` takes, e.g. a
    point the triangulation locates): with ``heading`` (rad), the nearest one *ahead* (see
    `ARC`; ``separation``: the wheel separation, m) where a ray at one of `BEARINGS` enters the
    eroded region -- a robot that cannot reverse gets there by a gentle forward turn, where
    the nearest point may lie beside it, out of reach of any turn it can make within a small
    set; else (no heading, or none ahead) the nearest one; failing those, the nearest such
    point on rings around the start (`_RING_RADII`).

    Raises:
        PlanningError: the start is closer than the bare radius to an obstacle or the edge, or
            no point of ``free`` is in straight reach (the message says there is no way back).
    """
    sx, sy = float(start[0]), float(start[1])
    c = clearance(field_size, obstacles, (sx, sy))
    bare = radius - recovery_margin
    if recovery_margin <= 0.0 or bare <= 0.0 or c < bare:
        raise PlanningError(
            f"the start ({sx:.3f}, {sy:.3f}) is {c:.4f} m clear of the nearest obstacle or the "
            f"field's edge, less than the bare radius {bare:.4f} m (the radius {radius:.4f} m "
            f"less the {recovery_margin:.4f} m recovery margin): no way back into the "
            "configuration space"
        )
    near_r = max(bare, min(radius, c) - ROOM)
    # The start must lie strictly inside the smaller disc's polygonal C-space: its
    # approximation may exceed the exact grown obstacles by at most half the gap.
    tol = min(tolerance, NEAR_TOLERANCE, max(1e-6, 0.5 * (c - near_r)))
    near = build_cspace(field_size, obstacles, near_r, tol)
    if not bool(shapely.contains_xy(near.free, sx, sy)):
        raise PlanningError(
            f"the start ({sx:.3f}, {sy:.3f}) is only {c - bare:.2e} m clear of the bare radius "
            f"{bare:.4f} m: no way back into the configuration space"
        )
    window = shapely.box(sx - REACH, sy - REACH, sx + REACH, sy + REACH)
    local = polygonal(shapely.intersection(free, window))

    def fits(q: Point) -> bool:
        return (
            math.hypot(q[0] - sx, q[1] - sy) > 0.0
            and (accept is None or accept(q))
            and _covers_segment(near.free, (sx, sy), q)
        )

    here = shapely.Point(sx, sy)
    inners = [(d, polygonal(shapely.buffer(local, -d))) for d in DEPTHS]
    inners = [(d, g) for d, g in inners if not g.is_empty]
    if heading is not None:
        for depth_in, inner in inners:
            best: tuple[float, Point] | None = None
            for bearing in BEARINGS:
                a = heading + bearing
                ray = shapely.LineString(
                    [(sx, sy), (sx + 2.0 * REACH * math.cos(a), sy + 2.0 * REACH * math.sin(a))]
                )
                hit = shapely.intersection(ray, inner)
                if hit.is_empty:
                    continue
                p, _ = shapely.ops.nearest_points(hit, here)
                q = (float(p.x), float(p.y))
                d = math.hypot(q[0] - sx, q[1] - sy)
                gentle = d >= ARC * separation * abs(math.sin(bearing))
                if gentle and (best is None or d < best[0]) and fits(q):
                    best = (d, q)
            if best is not None:
                return WayBack((sx, sy), best[1], near, c, radius - c, depth_in)
    for depth_in, inner in inners:
        p, _ = shapely.ops.nearest_points(inner, here)
        q = (float(p.x), float(p.y))
        if fits(q):
            return WayBack((sx, sy), q, near, c, radius - c, depth_in)
    # The segment to the nearest point crosses another obstacle's margin (a narrow gap):
    # points around the start, nearest first.
    ring_in = polygonal(shapely.buffer(local, -DEPTHS[-1]))
    ang = np.linspace(0.0, 2.0 * math.pi, _RING_DIRECTIONS, endpoint=False)
    rad = np.repeat(np.asarray(_RING_RADII), _RING_DIRECTIONS)
    px = sx + rad * np.tile(np.cos(ang), len(_RING_RADII))
    py = sy + rad * np.tile(np.sin(ang), len(_RING_RADII))
    ok: NDArray[np.bool_] = (
        np.asarray(shapely.contains_xy(ring_in, px, py), dtype=bool)
        if not ring_in.is_empty
        else np.zeros(px.shape, dtype=bool)
    )
    for x, y in zip(px[ok], py[ok], strict=True):
        q = (float(x), float(y))
        if fits(q):
            return WayBack((sx, sy), q, near, c, radius - c, 0.0)
    raise PlanningError(
        f"the start ({sx:.3f}, {sy:.3f}) is {radius - c:.4f} m inside the safety margin and no "
        f"point of the configuration space within {REACH:.2f} m is in straight reach through "
        f"the free space of a {near_r:.4f} m disc: no way back into the configuration space"
    )


def _point_along(line: Sequence[Point], distance: float) -> Point:
    """The point ``distance`` m along the polyline ``line`` (its end when shorter)."""
    left = distance
    for a, b in itertools.pairwise(line):
        seg = math.hypot(b[0] - a[0], b[1] - a[1])
        if seg >= left and seg > 0.0:
            t = left / seg
            return (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
        left -= seg
    return (float(line[-1][0]), float(line[-1][1]))


def forward_arc(start: Point, heading: float, end: Point, samples: int = 9) -> list[Point]:
    """Points of the circular arc that leaves ``start`` along ``heading`` (rad) and ends at
    ``end`` (the segment when ``end`` lies straight ahead; empty when it lies behind)."""
    dx, dy = end[0] - start[0], end[1] - start[1]
    d = math.hypot(dx, dy)
    if d == 0.0:
        return [start]
    bearing = math.remainder(math.atan2(dy, dx) - heading, 2.0 * math.pi)
    if abs(bearing) >= 0.5 * math.pi:
        return []
    if abs(bearing) < 1e-9:
        return [start, end]
    r = d / (2.0 * math.sin(bearing))  # signed: > 0 turning left
    cx, cy = start[0] - r * math.sin(heading), start[1] + r * math.cos(heading)
    a0 = math.atan2(start[1] - cy, start[0] - cx)
    out = []
    for t in np.linspace(0.0, 2.0 * bearing, samples):
        out.append((cx + abs(r) * math.cos(a0 + t), cy + abs(r) * math.sin(a0 + t)))
    out[-1] = (float(end[0]), float(end[1]))
    return out


def _overlap(a: ConvexPolygon, b: ConvexPolygon) -> float:
    v = a.intersection(b)
    if v.shape[0] < 3:
        return 0.0
    x, y = v[:, 0], v[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def start_sets(
    way: WayBack,
    heading: float,
    path: Sequence[Point],
    separation: float,
    following: ConvexPolygon,
) -> list[ConvexPolygon]:
    """The convex set(s) that lead from ``way.start`` to ``way.point`` before ``following``
    (the plan's first set, from ``way.point`` on; ``path``: the plan's waypoints, starting at
    ``way.point``).

    The set is a square around the start, out to the wheel separation and `PAST` beyond the
    point back (inside the field shrunk by ``way.near.radius``), cut nearest obstacle first by
    a line separating each of ``way.near``'s grown obstacles from a *seed* (IRIS's construction
    with a polygon for the seed): free for the disc of ``way.near.radius``, holding the start
    and the point back. The seed holds the start, the point back, the forward arc from the
    start along ``heading`` (rad) to it when that fits (:func:`forward_arc`), and the turn the
    robot -- unable to reverse -- needs to face the path point `AHEAD` along: a pivot on its
    inner wheel (see :func:`turn_seed`), with room around it (`TURN_PADS`); where that does not
    fit, part of the turn, the long way round, none. As a last resort,
    :func:`feasible_sets_inflated`'s sets of the segment in ``way.near``.

    Why not cut it to the seed's bounding box, as the unknown-map planner does: offline, the
    receding-horizon planner (whose speed never drops below a tenth of the top speed while it
    moves) then had to keep its first pieces in a set a few centimetres across, and its cold
    solves failed; the whole square reached the goal more often (10 of 12 starts pushed into
    the margin off the plain plan's path, 9 of 12 with the cut).

    Raises:
        PlanningError: no such set overlaps ``following`` by `MIN_OVERLAP`.
    """
    s, q = way.start, way.point
    near = way.near
    r = near.radius
    w, h = near.field_size
    rho = max(math.hypot(q[0] - s[0], q[1] - s[1]), separation) + PAST
    square = (
        max(s[0] - rho, r),
        max(s[1] - rho, r),
        min(s[0] + rho, w - r),
        min(s[1] + rho, h - r),
    )
    ahead = _point_along([s, *path], AHEAD)

    def usable(sets: list[ConvexPolygon]) -> bool:
        return (
            bool(sets)
            and sets[0].contains(s, tol=1e-9)
            and any(x.contains(q, tol=1e-9) for x in sets)
            and _overlap(sets[-1], following) >= MIN_OVERLAP
        )

    arc = forward_arc(s, heading, q)
    for with_arc, part, pad in itertools.product(
        (True, False) if len(arc) > 2 else (False,), TURN_PARTS, TURN_PADS
    ):
        seed = turn_seed(s, heading, q, ahead, separation, part)
        if with_arc:
            # The gentle forward turn to the point back, too.
            seed = shapely.convex_hull(shapely.union(seed, shapely.MultiPoint(arc)))
        if pad > 0.0:
            seed = shapely.buffer(seed, pad, quad_segs=4)
        region = region_around(seed, square, near.grown)
        if region is None:
            continue
        try:
            found = [strictly_convex(ConvexPolygon.from_vertices(region))]
        except (PlanningError, PolygonError):
            continue
        if usable(found):
            return found
    if square[0] < square[2] and square[1] < square[3]:
        try:
            found = feasible_sets_inflated([s, q], square, near.grown, grown_flat=near.grown_arrays)
        except PlanningError:
            found = []
        found = [strictly_convex(x) for x in found]
        if usable(found):
            return found
    raise PlanningError(
        f"no convex set free for a {r:.4f} m disc leads from the start ({s[0]:.3f}, "
        f"{s[1]:.3f}) to ({q[0]:.3f}, {q[1]:.3f}) and overlaps the plan's first set: no way "
        "back into the configuration space"
    )


def turn_seed(
    start: tuple[float, float],
    heading: float,
    back: tuple[float, float],
    ahead: tuple[float, float],
    separation: float,
    part: float,
) -> shapely.Geometry:
    """The convex hull of the start, the point ``back`` in the C-space, and ``part`` of the
    pivot on the inner wheel that turns the robot from ``heading`` (rad) to face ``ahead``
    (``part`` = -1: the whole turn the long way round, on the other wheel)."""
    pts = [start, back]
    d = (ahead[0] - start[0], ahead[1] - start[1])
    err = math.remainder(math.atan2(d[1], d[0]) - heading, 2.0 * math.pi) if any(d) else 0.0
    if part < 0.0:
        turn = err - math.copysign(2.0 * math.pi, err) if abs(err) > math.radians(2.0) else 0.0
    else:
        turn = part * err
    if abs(turn) > math.radians(2.0):
        # The rhc_planner's pivot turns 10 degrees past the heading it wants (pose latency).
        turn += math.copysign(TURN_OVERSHOOT, turn)
    if abs(turn) > math.radians(2.0):
        half = 0.5 * separation
        side = -1.0 if turn < 0.0 else 1.0  # the pivot wheel: right (clockwise) or left
        px = start[0] - side * half * math.sin(heading)
        py = start[1] + side * half * math.cos(heading)
        a0 = heading - side * 0.5 * math.pi  # the centre's angle about the pivot wheel
        for t in np.linspace(0.0, turn, 13 if abs(turn) <= math.pi else 25)[1:]:
            pts.append((px + half * math.cos(a0 + t), py + half * math.sin(a0 + t)))
    return shapely.convex_hull(shapely.MultiPoint(pts))


def region_around(
    seed: shapely.Geometry, square: tuple[float, float, float, float], grown: Any
) -> np.ndarray | None:
    """``square`` (x0, y0, x1, y1) cut, nearest obstacle first, by the line through each
    convex grown obstacle's point nearest to ``seed`` perpendicular to that direction, for
    every obstacle still reaching into the region (ccw vertices); None when ``seed`` meets an
    obstacle or does not fit in the square."""
    x0, y0, x1, y1 = square
    if not (x0 < x1 and y0 < y1):
        return None
    region = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)
    polys = [shapely.Polygon(g) for g in grown if len(g) >= 3]
    for ob in sorted(polys, key=lambda o: float(shapely.distance(seed, o))):
        current = shapely.Polygon(region)
        if shapely.intersection(current, ob).area <= 1e-12:
            continue
        dist = float(shapely.distance(seed, ob))
        if dist <= 1e-9:
            return None
        ps, po = shapely.ops.nearest_points(seed, ob)
        n = np.array([po.x - ps.x, po.y - ps.y]) / dist
        region = clip_halfplane(region, n, float(n @ np.array([po.x, po.y])))
        if region.shape[0] < 3:
            return None
    if not shapely.Polygon(region).buffer(1e-9).covers(seed):
        return None
    return region


def strictly_convex(p: ConvexPolygon) -> ConvexPolygon:
    """``p`` without its (nearly) flat vertices, so that it stays a valid convex polygon when
    its vertices go out as float32 (``hierplan_msgs/ConvexPolygon`` carries Point32) and the
    rhc_planner validates it with :meth:`ConvexPolygon.from_vertices`.

    Algorithm A's hulls keep vertices between two nearly collinear edges (many next to the
    recovery patch, whose boundary runs a few millimetres from the C-space's); rounded to
    float32 such a vertex can turn the wrong way (seen in a closed-loop run: the plan was
    refused as "not convex"). A vertex within `FLAT` m of the chord between its neighbours
    is dropped, which moves the set's boundary by at most that much.

    Raises:
        PlanningError: the set is not a valid convex polygon.
    """
    v = np.asarray(p.vertices, dtype=np.float64)
    while v.shape[0] > 3:
        prev, nxt = np.roll(v, 1, axis=0), np.roll(v, -1, axis=0)
        chord = nxt - prev
        length = np.hypot(chord[:, 0], chord[:, 1])
        # Distance of each vertex from the chord of its neighbours (> 0: convex, ccw).
        cross = chord[:, 0] * (v[:, 1] - prev[:, 1]) - chord[:, 1] * (v[:, 0] - prev[:, 0])
        height = -cross / np.where(length > 0.0, length, 1.0)
        i = int(np.argmin(height))
        if height[i] > FLAT:
            break
        v = np.delete(v, i, axis=0)
    try:
        return ConvexPolygon.from_vertices(v)
    except PolygonError as exc:
        raise PlanningError(f"a feasible set is not convex: {exc}") from exc


def polygonal(g: shapely.Geometry) -> shapely.Geometry:
    """``g`` without its lower-dimensional parts (lines, points of a GeometryCollection)."""
    if isinstance(g, shapely.Polygon | shapely.MultiPolygon):
        return g
    parts = [p for p in shapely.get_parts(g) if isinstance(p, shapely.Polygon) and p.area > 0]
    if not parts:
        return shapely.Polygon()
    return parts[0] if len(parts) == 1 else shapely.MultiPolygon(parts)
