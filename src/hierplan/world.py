"""The world file: a YAML description of the field, the robot, start, goal and obstacles (SI units).

Format (every length in metres, angles in radians, speeds in m/s)::

    name: paper-known                 # optional
    field: [3.6576, 2.4384]           # width, height; the field is [0, w] x [0, h] in frame map
    robot: {radius: 0.09, wheel_radius: 0.0254, wheel_separation: 0.1397,
            max_wheel_speed: 0.1524, min_wheel_speed: 0.0,   # rim speeds
            max_wheel_acceleration: 0.6}                     # optional, m/s^2
    start: [0.25, 0.25, 0.0]          # x, y, heading
    goal: [3.4, 2.19]                 # x, y
    obstacles:                        # simple polygons, vertices in either orientation
      - [[0.9, 1.16], [0.79, 1.22], [0.72, 1.44], [0.96, 1.58]]
      - outline: [[2.0, 0.5], [2.2, 0.5], [2.2, 0.7], [2.0, 0.7]]   # a moving obstacle
        motion: {velocity: [0.0, 0.05]}    # or {patrol: {path: [[x, y], ...], speed: v}}
        appear_at: 5.0                     # or {waypoints: [[t, x, y], ...]}; optional
    unknown: {grid_cells: [50, 50], sensor_horizon: 10}   # optional: unknown-map scenario

:func:`load_world` refuses every malformed file with a :class:`WorldError` naming the key and
the fault.

An obstacle is any simple polygon (:class:`~hierplan.geometry.SimplePolygon`): one convex
within :data:`~hierplan.geometry.CONVEX_TOLERANCE` is taken as its convex hull, a concave one
is cut into convex pieces. :attr:`World.obstacles` holds the convex pieces (what the planners,
the physics and the OCP consume; their union is exactly the obstacles), each with the id of the
obstacle it belongs to in :attr:`World.obstacle_ids`; :attr:`World.outlines` holds the
outlines, one per obstacle (for rendering, clearance and messages).

An obstacle written as a mapping may move (:mod:`hierplan.motion`): ``outline`` is where it is
when it appears (at ``appear_at``, s, default 0), ``motion`` translates it from there.
:attr:`World.obstacles` and :attr:`World.outlines` are the obstacles as written; the field at
world time ``t`` is :meth:`World.at` (a world whose obstacles are those present at ``t``, where
they are then) or :meth:`World.obstacles_at`. A world without motion is exactly as before, and
``at(t)`` is the world itself.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hierplan.errors import HierplanError
from hierplan.geometry import ConvexPolygon, PolygonError, SimplePolygon
from hierplan.motion import ConstantVelocity, Motion, ObstacleMotion, Patrol, TimedWaypoints

__all__ = [
    "BUNDLED_WORLDS",
    "MAP_FRAMES",
    "SAFETY_MARGIN",
    "Robot",
    "UnknownSettings",
    "World",
    "WorldError",
    "bundled_world_path",
    "load_world",
    "parse_world",
    "world_to_dict",
]

#: Worlds shipped with hierplan, by name.
BUNDLED_WORLDS = ("paper_known", "paper_unknown", "concave_field", "moving_field")


class WorldError(HierplanError):
    """A world file is missing, unreadable or malformed; the message names the key and fault."""


#: Default safety margin (m) the planners add to the bare robot radius: room for tracking and
#: localisation error, since the feasible sets' edges lie exactly one planned radius from the
#: obstacles. The one default; every node and the graph import it.
SAFETY_MARGIN = 0.02

#: The frame ids a pose, goal, map or plan may carry (REP 105: ``map``; empty means ``map``).
MAP_FRAMES = ("", "map")


@dataclass(frozen=True)
class Robot:
    """Differential-drive robot geometry and wheel limits (metres, m/s rim speed).

    ``max_wheel_acceleration`` (m/s^2 of rim speed) is the rate the motors can follow: the
    mid-level plans keep every wheel's acceleration within it, so ramp-limited motors track the
    plan instead of lagging behind it. It must not exceed the motors' ramp (a Qwerk's default
    16000 ticks/s^2 with 4096 ticks per revolution and the paper's 1 in wheels is 0.623 m/s^2).
    """

    radius: float = 0.09
    wheel_radius: float = 0.0254
    wheel_separation: float = 0.1397
    max_wheel_speed: float = 0.1524
    min_wheel_speed: float = 0.0
    max_wheel_acceleration: float = 0.6


@dataclass(frozen=True)
class UnknownSettings:
    """Settings of the unknown-environment scenario: grid size in cells and sensor horizon."""

    grid_cells: tuple[int, int] = (50, 50)
    sensor_horizon: int = 10


@dataclass(frozen=True)
class World:
    """A validated world.

    Attributes:
        obstacles: convex pieces (counter-clockwise) whose union is the obstacles.
        obstacle_ids: per piece, the id of the obstacle it belongs to (pieces of one
            obstacle share it); empty: 0..n-1, each piece its own obstacle.
        outline_polygons: the obstacles' outlines, in id order, when any obstacle has more
            than one piece: their pieces, concatenated, are ``obstacles`` (checked); empty
            when every piece is an obstacle of its own. Read :attr:`outlines`.
        motions: per outline (in the order of :attr:`outlines`), when and where it moves;
            empty: every obstacle stands where written from t = 0. ``obstacles`` and
            ``outlines`` are the obstacles as written (each where it appears).

    Raises:
        WorldError: ``obstacle_ids`` or ``outline_polygons`` do not match ``obstacles``, or
            ``motions`` does not have one entry per outline.
    """

    field_size: tuple[float, float]
    robot: Robot
    start: tuple[float, float, float]
    goal: tuple[float, float]
    obstacles: tuple[ConvexPolygon, ...]
    name: str = "world"
    unknown: UnknownSettings | None = None
    obstacle_ids: tuple[int, ...] = field(default=())
    outline_polygons: tuple[SimplePolygon, ...] = field(default=())
    motions: tuple[ObstacleMotion, ...] = field(default=())

    def __post_init__(self) -> None:
        n = len(self.obstacles)
        if self.motions and len(self.motions) != len(self.outlines):
            raise WorldError(
                f"motions: {len(self.motions)} entries for {len(self.outlines)} obstacles"
            )
        if not self.outline_polygons:
            return
        pieces = [p for o in self.outline_polygons for p in o.pieces]
        if len(pieces) != n or any(a is not b for a, b in zip(pieces, self.obstacles, strict=True)):
            raise WorldError(
                f"obstacles: {n} pieces that are not the {len(pieces)} pieces of the "
                f"{len(self.outline_polygons)} outlines"
            )
        if self.obstacle_ids:
            k = 0
            for o in self.outline_polygons:
                if len(set(self.obstacle_ids[k : k + len(o.pieces)])) != 1:
                    raise WorldError(f"obstacle_ids: pieces {k}.. of one outline have other ids")
                k += len(o.pieces)

    @functools.cached_property
    def outlines(self) -> tuple[SimplePolygon, ...]:
        """One outline per obstacle (a convex piece is its own), in the order of
        :attr:`outline_ids`."""
        if self.outline_polygons:
            return self.outline_polygons
        return tuple(SimplePolygon.from_convex(p) for p in self.obstacles)

    @functools.cached_property
    def outline_ids(self) -> tuple[int, ...]:
        """The id of each of :attr:`outlines` (that of its pieces)."""
        ids = self.obstacle_ids or tuple(range(len(self.obstacles)))
        if not self.outline_polygons:
            return tuple(ids)
        out, k = [], 0
        for o in self.outline_polygons:
            out.append(ids[k])
            k += len(o.pieces)
        return tuple(out)

    @functools.cached_property
    def moving_ids(self) -> frozenset[int]:
        """Ids of the obstacles that move (have a motion)."""
        if not self.motions:
            return frozenset()
        return frozenset(
            i for i, m in zip(self.outline_ids, self.motions, strict=True) if m.motion is not None
        )

    def obstacles_at(self, t: float) -> tuple[tuple[int, SimplePolygon], ...]:
        """Every obstacle present at world time ``t`` (s) as (id, outline where it is then;
        its ``pieces`` moved with it), in id order.

        Raises:
            WorldError: ``t`` is not finite.
        """
        if not math.isfinite(t):
            raise WorldError(f"time: must be finite, got {t!r}")
        if not self.motions:
            return tuple(zip(self.outline_ids, self.outlines, strict=True))
        out = []
        for oid, poly, m in zip(self.outline_ids, self.outlines, self.motions, strict=True):
            if m.present(t):
                out.append((oid, poly.translated(*m.offset(t))))
        return tuple(out)

    def at(self, t: float) -> World:
        """The field at world time ``t`` (s): a world without motions whose obstacles are those
        present at ``t``, where they are then, with their ids (this world itself when nothing
        moves or appears). Static obstacles keep their polygon objects.

        Raises:
            WorldError: ``t`` is not finite.
        """
        if not math.isfinite(t):
            raise WorldError(f"time: must be finite, got {t!r}")
        if not self.motions:
            return self
        present = self.obstacles_at(t)
        outlines = tuple(o for _, o in present)
        return dataclasses.replace(
            self,
            obstacles=tuple(p for o in outlines for p in o.pieces),
            obstacle_ids=tuple(i for i, o in present for _ in o.pieces),
            outline_polygons=() if all(o.convex for o in outlines) else outlines,
            motions=(),
        )

    @property
    def width(self) -> float:
        """Field width (m), along x."""
        return self.field_size[0]

    @property
    def height(self) -> float:
        """Field height (m), along y."""
        return self.field_size[1]

    def collisions(self) -> list[str]:
        """Describe every way start or goal touches an obstacle (closer than the robot radius).

        Returns human-readable messages; empty when start and goal are clear.
        """
        out: list[str] = []
        # Moving obstacles count where they are at t = 0; a goal is also checked against every
        # obstacle dropped in later without a motion (it would block the goal for good).
        at_start = self.obstacles_at(0.0)
        later = tuple(
            (oid, poly)
            for oid, poly, m in zip(self.outline_ids, self.outlines, self.motions, strict=False)
            if m.motion is None and not m.present(0.0)
        )
        for label, p in (("start", self.start[:2]), ("goal", self.goal)):
            for oid, poly in at_start + (later if label == "goal" else ()):
                m = -poly.margin(p)  # distance from the obstacle, negative inside
                if m < self.robot.radius:
                    depth = self.robot.radius - m
                    out.append(
                        f"{label} ({p[0]:.3f}, {p[1]:.3f}) is {depth:.3f} m inside obstacle {oid} "
                        f"grown by the robot radius {self.robot.radius:.3f} m"
                    )
            x, y = p
            edge = min(x, y, self.width - x, self.height - y)
            if edge < self.robot.radius:
                out.append(
                    f"{label} ({x:.3f}, {y:.3f}) is {self.robot.radius - edge:.3f} m too close to the "
                    f"field boundary for the robot radius {self.robot.radius:.3f} m"
                )
        return out


_TOP_KEYS = {"name", "field", "robot", "start", "goal", "obstacles", "unknown", "description"}
_ROBOT_KEYS = set(Robot.__dataclass_fields__)
_OBSTACLE_KEYS = ("outline", "motion", "appear_at")
_MOTION_KINDS = ("velocity", "patrol", "waypoints")


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise WorldError(f"{key}: expected a number, got {type(value).__name__} {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise WorldError(f"{key}: must be finite, got {value!r}")
    return x


def _vector(value: Any, key: str, n: int) -> tuple[float, ...]:
    if not isinstance(value, list | tuple):
        raise WorldError(f"{key}: expected a list of {n} numbers, got {type(value).__name__}")
    if len(value) != n:
        raise WorldError(f"{key}: expected {n} numbers, got {len(value)}")
    return tuple(_number(v, f"{key}[{i}]") for i, v in enumerate(value))


def _require(data: Mapping[str, Any], key: str, where: str = "") -> Any:
    if key not in data:
        raise WorldError(f"{where}{key}: missing required key")
    return data[key]


def _keys(data: Any, key: str, allowed: tuple[str, ...]) -> Mapping[str, Any]:
    if not isinstance(data, Mapping):
        raise WorldError(f"{key}: expected a mapping, got {type(data).__name__}")
    bad = sorted(set(map(str, data)) - set(allowed))
    if bad:
        raise WorldError(f"{key}.{bad[0]}: unknown key (allowed: {', '.join(allowed)})")
    return data


def _points(value: Any, key: str, n: int, least: int) -> list[tuple[float, ...]]:
    if not isinstance(value, list | tuple):
        raise WorldError(f"{key}: expected a list of points, got {type(value).__name__}")
    if len(value) < least:
        raise WorldError(f"{key}: needs at least {least} points, got {len(value)}")
    return [_vector(p, f"{key}[{j}]", n) for j, p in enumerate(value)]


def _parse_motion(
    raw: Any, key: str, outline: SimplePolygon, field_size: tuple[float, float]
) -> Motion:
    """One obstacle's ``motion`` entry, checked to keep the outline inside the field."""
    spec = _keys(raw, key, _MOTION_KINDS)
    if len(spec) != 1:
        raise WorldError(
            f"{key}: expected exactly one of {', '.join(_MOTION_KINDS)}, got "
            f"{', '.join(map(str, spec)) or 'none'}"
        )
    kind = str(next(iter(spec)))
    k = f"{key}.{kind}"
    w, h = field_size
    v = outline.vertices
    x0, y0 = (float(c) for c in v.min(axis=0))
    x1, y1 = (float(c) for c in v.max(axis=0))
    tol = 1e-9 * max(w, h)
    motion: Motion
    if kind == "velocity":
        vx, vy = _vector(spec[kind], k, 2)
        if x0 < -tol or y0 < -tol or x1 > w + tol or y1 > h + tol:
            raise WorldError(
                f"{k}: the outline [{x0}, {x1}] x [{y0}, {y1}] is not inside the field "
                f"[0, {w}] x [0, {h}] (an obstacle with a velocity bounces off the field's edges)"
            )
        return ConstantVelocity.for_field((vx, vy), (x0, y0, x1, y1), field_size)
    if kind == "patrol":
        p = _keys(spec[kind], k, ("path", "speed"))
        pts = _points(_require(p, "path", f"{k}."), f"{k}.path", 2, 2)
        speed = _number(_require(p, "speed", f"{k}."), f"{k}.speed")
        if speed <= 0.0:
            raise WorldError(f"{k}.speed: must be positive (m/s), got {speed}")
        path = tuple((a, b) for a, b in pts)
        if all(q == path[0] for q in path):
            raise WorldError(f"{k}.path: the path has zero length (every point is {path[0]})")
        motion = Patrol(path, speed)
        where, ref = f"{k}.path", [(x, y) for x, y in path]
    else:
        pts = _points(spec[kind], k, 3, 2)
        for j, (t, _, _) in enumerate(pts):
            if t < 0.0:
                raise WorldError(f"{k}[{j}][0]: time must be >= 0 s, got {t}")
            if j and t <= pts[j - 1][0]:
                raise WorldError(
                    f"{k}[{j}][0]: time {t} s is not after the previous {pts[j - 1][0]} s "
                    "(waypoint times must increase)"
                )
        motion = TimedWaypoints(tuple((t, x, y) for t, x, y in pts))
        where, ref = k, [(x, y) for _, x, y in pts]
    ox, oy = ref[0]
    for j, (x, y) in enumerate(ref):
        dx, dy = x - ox, y - oy
        if x0 + dx < -tol or y0 + dy < -tol or x1 + dx > w + tol or y1 + dy > h + tol:
            raise WorldError(
                f"{where}[{j}]: the obstacle leaves the field there: its outline spans "
                f"[{x0 + dx:.4f}, {x1 + dx:.4f}] x [{y0 + dy:.4f}, {y1 + dy:.4f}], the field "
                f"[0, {w}] x [0, {h}]"
            )
    return motion


def parse_world(data: Any, name: str = "world") -> World:
    """Validate a world given as parsed YAML (a mapping) and return a :class:`World`.

    Raises:
        WorldError: naming the key and the fault for every malformed entry.
    """
    if not isinstance(data, Mapping):
        raise WorldError(f"world: expected a mapping at the top level, got {type(data).__name__}")
    unknown_keys = sorted(set(map(str, data)) - _TOP_KEYS)
    if unknown_keys:
        raise WorldError(
            f"{unknown_keys[0]}: unknown key (allowed: {', '.join(sorted(_TOP_KEYS))})"
        )

    w, h = _vector(_require(data, "field"), "field", 2)
    if w <= 0 or h <= 0:
        raise WorldError(f"field: width and height must be positive, got [{w}, {h}]")

    robot_raw = data.get("robot", {})
    if not isinstance(robot_raw, Mapping):
        raise WorldError(f"robot: expected a mapping, got {type(robot_raw).__name__}")
    bad = sorted(set(map(str, robot_raw)) - _ROBOT_KEYS)
    if bad:
        raise WorldError(f"robot.{bad[0]}: unknown key (allowed: {', '.join(sorted(_ROBOT_KEYS))})")
    rvals = {k: _number(v, f"robot.{k}") for k, v in robot_raw.items()}
    robot = Robot(**rvals)
    for k in ("radius", "wheel_radius", "wheel_separation", "max_wheel_speed",
              "max_wheel_acceleration"):  # fmt: skip
        if getattr(robot, k) <= 0:
            raise WorldError(f"robot.{k}: must be positive, got {getattr(robot, k)}")
    if robot.min_wheel_speed < 0:
        raise WorldError(
            f"robot.min_wheel_speed: must be >= 0 (the wheels cannot reverse), "
            f"got {robot.min_wheel_speed}"
        )
    if robot.min_wheel_speed > robot.max_wheel_speed:
        raise WorldError(
            f"robot.min_wheel_speed: {robot.min_wheel_speed} is above "
            f"robot.max_wheel_speed {robot.max_wheel_speed}"
        )

    start_raw = _require(data, "start")
    if isinstance(start_raw, list | tuple) and len(start_raw) == 2:
        start = (*_vector(start_raw, "start", 2), 0.0)
    else:
        start = _vector(start_raw, "start", 3)
    goal = _vector(_require(data, "goal"), "goal", 2)
    for label, (x, y) in (("start", start[:2]), ("goal", goal)):
        if not (0.0 <= x <= w and 0.0 <= y <= h):
            raise WorldError(f"{label}: ({x}, {y}) is outside the field [0, {w}] x [0, {h}]")

    obs_raw = data.get("obstacles", [])
    if obs_raw is None:
        obs_raw = []
    if not isinstance(obs_raw, list):
        raise WorldError(f"obstacles: expected a list of polygons, got {type(obs_raw).__name__}")
    outlines: list[SimplePolygon] = []
    motions: list[ObstacleMotion] = []
    for i, entry in enumerate(obs_raw):
        key = f"obstacles[{i}]"
        spec: Mapping[str, Any] = {}
        poly = entry
        if isinstance(entry, Mapping):
            spec = _keys(entry, key, _OBSTACLE_KEYS)
            poly = _require(spec, "outline", f"{key}.")
            key = f"{key}.outline"
        if not isinstance(poly, list):
            raise WorldError(
                f"{key}: expected a list of [x, y] vertices (or a mapping with outline, motion, "
                f"appear_at), got {type(poly).__name__}"
            )
        verts = [_vector(p, f"{key}[{j}]", 2) for j, p in enumerate(poly)]
        try:
            outline = SimplePolygon.from_vertices(verts)
        except PolygonError as exc:
            raise WorldError(f"{key}: {exc}") from exc
        outlines.append(outline)
        appear = _number(spec.get("appear_at", 0.0), f"obstacles[{i}].appear_at")
        if appear < 0.0:
            raise WorldError(f"obstacles[{i}].appear_at: must be >= 0 s, got {appear}")
        motion = None
        if spec.get("motion") is not None:
            motion = _parse_motion(spec["motion"], f"obstacles[{i}].motion", outline, (w, h))
        motions.append(ObstacleMotion(motion, appear))

    unknown: UnknownSettings | None = None
    if "unknown" in data:
        u = data["unknown"]
        if not isinstance(u, Mapping):
            raise WorldError(f"unknown: expected a mapping, got {type(u).__name__}")
        extra = sorted(set(map(str, u)) - {"grid_cells", "sensor_horizon"})
        if extra:
            raise WorldError(
                f"unknown.{extra[0]}: unknown key (allowed: grid_cells, sensor_horizon)"
            )
        cells = _vector(u.get("grid_cells", [50, 50]), "unknown.grid_cells", 2)
        horizon = _number(u.get("sensor_horizon", 10), "unknown.sensor_horizon")
        if any(c < 2 or c != int(c) for c in cells):
            raise WorldError(f"unknown.grid_cells: expected two integers >= 2, got {list(cells)}")
        if horizon < 1 or horizon != int(horizon):
            raise WorldError(f"unknown.sensor_horizon: expected an integer >= 1, got {horizon}")
        unknown = UnknownSettings(
            grid_cells=(int(cells[0]), int(cells[1])), sensor_horizon=int(horizon)
        )

    wname = data.get("name", name)
    if not isinstance(wname, str):
        raise WorldError(f"name: expected a string, got {type(wname).__name__}")
    return World(
        field_size=(w, h),
        robot=robot,
        start=(start[0], start[1], start[2]),
        goal=(goal[0], goal[1]),
        obstacles=tuple(p for o in outlines for p in o.pieces),
        name=wname,
        unknown=unknown,
        obstacle_ids=tuple(i for i, o in enumerate(outlines) for _ in o.pieces),
        outline_polygons=() if all(o.convex for o in outlines) else tuple(outlines),
        motions=() if all(m.static for m in motions) else tuple(motions),
    )


def bundled_world_path(name: str) -> Path:
    """Path of a bundled world (see :data:`BUNDLED_WORLDS`).

    Raises:
        WorldError: no bundled world has that name.
    """
    if name not in BUNDLED_WORLDS:
        raise WorldError(f"no bundled world {name!r} (have: {', '.join(BUNDLED_WORLDS)})")
    return Path(str(resources.files("hierplan") / "worlds" / f"{name}.yaml"))


def load_world(path: str | Path) -> World:
    """Read and validate a world file; a bare bundled name (``paper_known``) also works.

    Raises:
        WorldError: the file is missing, unreadable, not YAML, or malformed.
    """
    p = Path(path)
    if not p.exists() and str(path) in BUNDLED_WORLDS:
        p = bundled_world_path(str(path))
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise WorldError(f"{p}: no such world file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise WorldError(f"{p}: cannot read: {exc}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise WorldError(f"{p}: not valid YAML: {exc}") from exc
    return parse_world(data, name=p.stem)


def world_to_dict(world: World) -> dict[str, Any]:
    """The world as plain data in the file format (obstacle outlines counter-clockwise)."""
    out: dict[str, Any] = {
        "name": world.name,
        "field": list(world.field_size),
        "robot": {k: getattr(world.robot, k) for k in Robot.__dataclass_fields__},
        "start": list(world.start),
        "goal": list(world.goal),
        "obstacles": [np.round(p.vertices, 6).tolist() for p in world.outlines],
    }
    for k, m in enumerate(world.motions):
        if m.static:
            continue
        entry: dict[str, Any] = {"outline": out["obstacles"][k]}
        if m.motion is not None:
            entry["motion"] = m.motion.to_dict()
        if m.appear_at > 0.0:
            entry["appear_at"] = m.appear_at
        out["obstacles"][k] = entry
    if world.unknown is not None:
        out["unknown"] = {
            "grid_cells": list(world.unknown.grid_cells),
            "sensor_horizon": world.unknown.sensor_horizon,
        }
    return out
