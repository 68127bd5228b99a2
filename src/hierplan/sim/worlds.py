"""Random worlds at the paper's obstacle density, each with a path for the robot's grown disc.

:func:`random_world` draws convex obstacles (3-8 vertices, at least :data:`MIN_OBSTACLE_WIDTH`
wide in every direction) into a field sized so that the area per obstacle matches the paper's
(12 ft x 8 ft holding six), starts the robot in the lower-left corner with a random heading
and puts the goal in the far corner. A world is kept only when :func:`reachable` finds a path
for the disc of radius ``Robot().radius + SAFETY_MARGIN``; otherwise the generator draws again
from the same seeded stream, so a seed always gives the same world.

:func:`random_concave_world` mixes in L- and U-shaped obstacles (a U's notch is wide enough
for the disc to drive in: a trap).

:func:`reachable` is deliberately independent of the project's planners: it rasterises the
free space with shapely and flood-fills it with scipy.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import shapely
import yaml
from numpy.typing import NDArray
from scipy import ndimage

from hierplan.errors import HierplanError
from hierplan.geometry import ConvexPolygon, SimplePolygon
from hierplan.world import SAFETY_MARGIN, Robot, World, world_to_dict

__all__ = [
    "AREA_PER_OBSTACLE",
    "DEFAULT_OBSTACLE_COUNTS",
    "MIN_OBSTACLE_WIDTH",
    "WorldGenerationError",
    "dump_world",
    "min_width",
    "planning_radius",
    "random_concave_world",
    "random_field",
    "random_world",
    "random_world_name",
    "random_world_specs",
    "random_worlds",
    "reachable",
]

FloatArray = NDArray[np.float64]

#: The paper's field (m) and its obstacle density: 12 ft x 8 ft holding six obstacles.
_PAPER_FIELD = (3.6576, 2.4384)
#: Field area per obstacle (m^2) at the paper's density.
AREA_PER_OBSTACLE = _PAPER_FIELD[0] * _PAPER_FIELD[1] / 6.0
#: Smallest width (m) of every generated obstacle, measured in every direction.
MIN_OBSTACLE_WIDTH = 0.04
#: Obstacle counts :func:`random_worlds` cycles through by default.
DEFAULT_OBSTACLE_COUNTS = (6, 12, 25)

#: Start and goal sit this far (m) from the corner walls, as in the paper.
_CORNER = 0.25
#: Smallest gap (m) between two obstacles, and between an obstacle and a wall: they never
#: touch, so each stays a separate convex blob, but may be much closer than the robot is wide.
_MIN_GAP = 0.005
#: Extra clearance (m) of every obstacle from start and goal beyond the grown radius, so the
#: robot can turn on the spot from any heading.
_ENDPOINT_ROOM = 0.05
#: Share of small obstacles (4-8 cm across); the rest are 12-25 cm across.
_SMALL_SHARE = 0.2
_MAX_ATTEMPTS = 100
#: Coordinates are rounded to this many decimals (the world file's precision), so a world
#: written by :func:`dump_world` reads back identical.
_DECIMALS = 6


class WorldGenerationError(HierplanError):
    """No valid reachable world could be drawn for the requested parameters."""


def planning_radius(robot: Robot | None = None) -> float:
    """Radius (m) of the disc the planners keep clear: the robot radius plus the safety margin."""
    return (robot or Robot()).radius + SAFETY_MARGIN


def random_world_name(n_obstacles: int, seed: int) -> str:
    """The name :func:`random_world` gives its world, e.g. ``random-12-s1017``."""
    return f"random-{n_obstacles}-s{seed}"


def random_field(n_obstacles: int) -> tuple[float, float]:
    """Field size (m) holding ``n_obstacles`` at the paper's density, with the paper's 3:2 aspect.

    Six obstacles give the paper's field; the field never shrinks below 1.2 m x 0.8 m.
    """
    area = max(n_obstacles, 1) * AREA_PER_OBSTACLE
    aspect = _PAPER_FIELD[0] / _PAPER_FIELD[1]
    h = max(math.sqrt(area / aspect), 0.8)
    return (round(aspect * h, 4), round(h, 4))


def min_width(vertices: FloatArray) -> float:
    """Minimum width (m) of a convex polygon: the narrowest slab between two parallel lines
    that holds it. For a convex polygon one of the lines carries an edge, so the minimum is
    taken over the edges of the largest vertex distance from that edge's line."""
    v = np.asarray(vertices, dtype=np.float64)
    e = np.roll(v, -1, axis=0) - v
    n = np.column_stack([-e[:, 1], e[:, 0]]) / np.hypot(e[:, 0], e[:, 1])[:, None]
    proj = n @ v.T  # proj[i, k]: vertex k along the normal of edge i
    return float((proj.max(axis=1) - proj.min(axis=1)).min())


def _shape(rng: np.random.Generator) -> FloatArray:
    """Vertices of one convex obstacle centred on the origin (m), 3-8 of them.

    A small obstacle is 4-8 cm wide (its minimum width) and compact; a large one is 12-25 cm
    across (its diameter) and at least a third as wide, so never a sliver.
    """
    small = rng.random() < _SMALL_SHARE
    size = rng.uniform(0.04, 0.08) if small else rng.uniform(0.12, 0.25)
    while True:
        k = int(rng.integers(3, 9))
        step = 2.0 * math.pi / k
        ang = np.arange(k) * step + rng.uniform(-0.35, 0.35, k) * step
        aspect = rng.uniform(0.45, 1.0)
        pts = np.column_stack([np.cos(ang), aspect * np.sin(ang)])
        phi = rng.uniform(0.0, math.pi)
        rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
        pts = pts @ rot.T
        diameter = float(np.max(np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))))
        width = min_width(pts)
        if width < (0.5 if small else 0.35) * diameter:
            continue  # too elongated for its size class: draw another shape
        # Small: scaled to the drawn width. Large: to the drawn diameter, then widened to the
        # minimum if need be. A hair extra so rounding to the file precision keeps the minimum.
        scale = size / width if small else size / diameter
        scale = max(scale, MIN_OBSTACLE_WIDTH / width) * (1.0 + 1e-4)
        out: FloatArray = pts * scale
        return out


def _free_spot(
    pts: FloatArray,
    field: tuple[float, float],
    keep_clear: Sequence[tuple[float, float]],
    clear_radius: float,
    placed: list[shapely.Polygon],
) -> shapely.Polygon | None:
    """The polygon of ``pts`` (m) when it lies ``_MIN_GAP`` inside the field, ``clear_radius``
    from every point of ``keep_clear`` and ``_MIN_GAP`` from every ``placed`` one, else
    ``None`` (``placed`` is not changed)."""
    w, h = field
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    if lo[0] < _MIN_GAP or lo[1] < _MIN_GAP or hi[0] > w - _MIN_GAP or hi[1] > h - _MIN_GAP:
        return None
    poly = shapely.Polygon(pts)
    if any(poly.distance(shapely.Point(p)) < clear_radius for p in keep_clear):
        return None
    if any(poly.distance(q) < _MIN_GAP for q in placed):
        return None
    return poly


def _obstacle(
    rng: np.random.Generator,
    field: tuple[float, float],
    keep_clear: Sequence[tuple[float, float]],
    clear_radius: float,
    placed: list[shapely.Polygon],
) -> ConvexPolygon | None:
    """One obstacle placed uniformly in the field, or ``None`` when the draw does not fit."""
    w, h = field
    pts = _shape(rng) + rng.uniform([0.0, 0.0], [w, h])
    pts = np.round(pts, _DECIMALS)
    poly = _free_spot(pts, field, keep_clear, clear_radius, placed)
    if poly is None:
        return None
    convex = ConvexPolygon.from_vertices(pts)
    if min_width(convex.vertices) < MIN_OBSTACLE_WIDTH:
        return None
    placed.append(poly)
    return convex


def random_world(n_obstacles: int, seed: int) -> World:
    """A random world of ``n_obstacles`` convex obstacles at the paper's density (see
    :func:`random_field`), start at (0.25, 0.25) with a random heading (rad), goal at
    (w - 0.25, h - 0.25), the paper's robot, named :func:`random_world_name`.

    Every obstacle has 3-8 vertices and is at least :data:`MIN_OBSTACLE_WIDTH` wide in every
    direction; most are 12-25 cm across, some 4-8 cm. Obstacles never overlap or touch but may
    leave gaps narrower than the robot. :func:`reachable` holds for :func:`planning_radius`;
    draws that fail it are discarded. Deterministic in ``(n_obstacles, seed)``.

    Raises:
        WorldGenerationError: ``n_obstacles`` is negative, or no reachable world was drawn.
    """
    if n_obstacles < 0:
        raise WorldGenerationError(f"n_obstacles must be >= 0, got {n_obstacles}")
    robot = Robot()
    radius = planning_radius(robot)
    field = random_field(n_obstacles)
    w, h = field
    start_xy = (_CORNER, _CORNER)
    goal = (round(w - _CORNER, _DECIMALS), round(h - _CORNER, _DECIMALS))
    rng = np.random.default_rng([n_obstacles, abs(seed), int(seed < 0)])
    theta = round(float(rng.uniform(-math.pi, math.pi)), _DECIMALS)
    for _ in range(_MAX_ATTEMPTS):
        placed: list[shapely.Polygon] = []
        obstacles: list[ConvexPolygon] = []
        tries = 0
        while len(obstacles) < n_obstacles and tries < 500 * n_obstacles:
            tries += 1
            ob = _obstacle(rng, field, (start_xy, goal), radius + _ENDPOINT_ROOM, placed)
            if ob is not None:
                obstacles.append(ob)
        if len(obstacles) < n_obstacles:
            continue
        world = World(
            field_size=field,
            robot=robot,
            start=(start_xy[0], start_xy[1], theta),
            goal=goal,
            obstacles=tuple(obstacles),
            name=random_world_name(n_obstacles, seed),
            obstacle_ids=tuple(range(len(obstacles))),
        )
        if not world.collisions() and reachable(world, radius):
            return world
    raise WorldGenerationError(
        f"no reachable world with {n_obstacles} obstacles after {_MAX_ATTEMPTS} draws (seed {seed})"
    )


def _concave_shape(rng: np.random.Generator) -> FloatArray:
    """Vertices of an L or a U centred on its bounding box at the origin (m), rotated at random.

    Arms 6-12 cm thick; an L's legs 30-55 cm long; a U 40-60 cm wide, its notch at least
    28 cm across (the planned disc is 22 cm) and 15-40 cm deep.
    """
    t = rng.uniform(0.06, 0.12)
    if rng.random() < 0.5:
        a, b = rng.uniform(0.3, 0.55, 2)
        pts = np.array([[0, 0], [a, 0], [a, t], [t, t], [t, b], [0, b]])
    else:
        a = rng.uniform(max(0.4, 0.28 + 2 * t), 0.6)
        b = t + rng.uniform(0.15, 0.4)
        pts = np.array([[0, 0], [a, 0], [a, b], [a - t, b], [a - t, t], [t, t], [t, b], [0, b]])
    pts = pts - 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    phi = rng.uniform(0.0, 2.0 * math.pi)
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    out: FloatArray = pts @ rot.T
    return out


def _place_concave(
    rng: np.random.Generator,
    field: tuple[float, float],
    keep_clear: Sequence[tuple[float, float]],
    clear_radius: float,
    placed: list[shapely.Polygon],
) -> SimplePolygon | None:
    """One L or U placed uniformly in the field, or ``None`` when the draw does not fit."""
    w, h = field
    pts = np.round(_concave_shape(rng) + rng.uniform([0.0, 0.0], [w, h]), _DECIMALS)
    poly = _free_spot(pts, field, keep_clear, clear_radius, placed)
    if poly is None:
        return None
    placed.append(poly)
    return SimplePolygon.from_vertices(pts)


def random_concave_world(n_obstacles: int, seed: int, concave_share: float = 0.5) -> World:
    """A random world like :func:`random_world` (same field, start, goal and robot) whose
    obstacles are, each with probability ``concave_share``, an L or a U (see
    :func:`_concave_shape`), else a convex obstacle of :func:`random_world`'s kind; named
    ``concave-{n}-s{seed}``. :func:`reachable` holds for :func:`planning_radius`.
    Deterministic in ``(n_obstacles, seed, concave_share)``.

    Raises:
        WorldGenerationError: ``n_obstacles`` is negative, ``concave_share`` is not in
            [0, 1], or no reachable world was drawn.
    """
    if n_obstacles < 0:
        raise WorldGenerationError(f"n_obstacles must be >= 0, got {n_obstacles}")
    if not 0.0 <= concave_share <= 1.0:
        raise WorldGenerationError(f"concave_share must be in [0, 1], got {concave_share}")
    robot = Robot()
    radius = planning_radius(robot)
    field = random_field(n_obstacles)
    w, h = field
    start_xy = (_CORNER, _CORNER)
    goal = (round(w - _CORNER, _DECIMALS), round(h - _CORNER, _DECIMALS))
    rng = np.random.default_rng([n_obstacles, abs(seed), int(seed < 0), 1])
    theta = round(float(rng.uniform(-math.pi, math.pi)), _DECIMALS)
    ends = (start_xy, goal)
    for _ in range(_MAX_ATTEMPTS):
        placed: list[shapely.Polygon] = []
        outlines: list[SimplePolygon] = []
        tries = 0
        while len(outlines) < n_obstacles and tries < 500 * n_obstacles:
            tries += 1
            if rng.random() < concave_share:
                ob = _place_concave(rng, field, ends, radius + _ENDPOINT_ROOM, placed)
            else:
                convex = _obstacle(rng, field, ends, radius + _ENDPOINT_ROOM, placed)
                ob = None if convex is None else SimplePolygon.from_convex(convex)
            if ob is not None:
                outlines.append(ob)
        if len(outlines) < n_obstacles:
            continue
        world = World(
            field_size=field,
            robot=robot,
            start=(start_xy[0], start_xy[1], theta),
            goal=goal,
            obstacles=tuple(p for o in outlines for p in o.pieces),
            name=f"concave-{n_obstacles}-s{seed}",
            obstacle_ids=tuple(i for i, o in enumerate(outlines) for _ in o.pieces),
            outline_polygons=tuple(outlines),
        )
        if not world.collisions() and reachable(world, radius):
            return world
    raise WorldGenerationError(
        f"no reachable world with {n_obstacles} obstacles after {_MAX_ATTEMPTS} draws (seed {seed})"
    )


def random_world_specs(
    count: int, obstacles: Sequence[int] = DEFAULT_OBSTACLE_COUNTS, seed: int = 0
) -> Iterator[tuple[int, int]]:
    """``(n_obstacles, seed)`` of the ``count`` worlds of :func:`random_worlds`: world ``i``
    has ``obstacles[i % len(obstacles)]`` obstacles and seed ``seed + i``.

    Raises:
        ValueError: ``obstacles`` is empty.
    """
    if not obstacles:
        raise ValueError("obstacles: need at least one obstacle count")
    for i in range(count):
        yield obstacles[i % len(obstacles)], seed + i


def random_worlds(
    count: int, obstacles: Sequence[int] = DEFAULT_OBSTACLE_COUNTS, seed: int = 0
) -> Iterator[World]:
    """``count`` worlds of :func:`random_world`, obstacle counts cycling through ``obstacles``,
    world ``i`` drawn with seed ``seed + i`` (see :func:`random_world_specs`).

    Raises:
        ValueError: ``obstacles`` is empty.
        WorldGenerationError: as :func:`random_world`.
    """
    for n, s in random_world_specs(count, obstacles, seed):
        yield random_world(n, s)


def reachable(world: World, radius: float, resolution: float = 0.01) -> bool:
    """Whether a disc of ``radius`` (m) can move from ``world.start`` to ``world.goal`` without
    touching an obstacle or leaving the field, decided on a grid of ``resolution`` (m) cells.

    A cell counts as free only when every point of it is at least ``radius`` from every
    obstacle and wall (its centre clears them by ``radius`` plus half the cell diagonal), so a
    4-connected chain of free cells is a real path: the answer is conservative. Gaps within
    about one cell diagonal of the disc's diameter count as closed. Uses shapely and scipy
    only, none of the project's planners.

    Raises:
        ValueError: ``radius`` is negative or ``resolution`` not positive.
    """
    if not radius >= 0.0:
        raise ValueError(f"radius must be >= 0, got {radius}")
    if not resolution > 0.0:
        raise ValueError(f"resolution must be > 0, got {resolution}")
    w, h = world.field_size
    half_diag = resolution / math.sqrt(2.0)
    # shapely's buffer approximates each rounded corner by chords inside the true arc; the
    # extra millimetre covers that shortfall (under 0.2 mm at 16 segments per quarter circle).
    grow = radius + half_diag + 1e-3
    nx, ny = max(math.ceil(w / resolution), 1), max(math.ceil(h / resolution), 1)
    xs = (np.arange(nx) + 0.5) * (w / nx)
    ys = (np.arange(ny) + 0.5) * (h / ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    free = (gx >= grow) & (gx <= w - grow) & (gy >= grow) & (gy <= h - grow)
    if world.obstacles:
        grown = shapely.union_all(
            [shapely.Polygon(p.vertices).buffer(grow, quad_segs=16) for p in world.obstacles]
        )
        shapely.prepare(grown)
        free &= ~shapely.contains_xy(grown, gx, gy)
        free &= ~shapely.intersects_xy(grown.boundary, gx, gy)
    labels, _ = ndimage.label(free)

    def cell(x: float, y: float) -> int:
        i = min(max(int(x / (w / nx)), 0), nx - 1)
        j = min(max(int(y / (h / ny)), 0), ny - 1)
        return int(labels[i, j])

    a, b = cell(*world.start[:2]), cell(*world.goal)
    return a != 0 and a == b


def dump_world(world: World, path: str | Path) -> Path:
    """Write ``world`` as a world file that :func:`hierplan.world.load_world` reads back
    (atomically: a temporary file in the same directory, then a rename). Creates parent
    directories. Returns the path written.

    Raises:
        OSError: the file cannot be written.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    text = yaml.safe_dump(world_to_dict(world), sort_keys=False, default_flow_style=None)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; an output file is for everyone
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p
