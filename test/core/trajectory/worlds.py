"""Worlds and corridors for the trajectory tests and benchmark (seeded, reproducible)."""

from __future__ import annotations

import math

import numpy as np

from hierplan.geometry import ConvexPolygon
from hierplan.world import Robot, World, load_world

PAPER = load_world("paper_known")
#: Paper field area per obstacle (m^2): 12 ft x 8 ft holding six obstacles.
AREA_PER_OBSTACLE = PAPER.width * PAPER.height / 6.0


def box(x0: float, x1: float, y0: float, y1: float) -> ConvexPolygon:
    """Axis-aligned rectangle [x0, x1] x [y0, y1] (m)."""
    return ConvexPolygon.from_vertices([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


#: An L-shaped corridor of two overlapping rectangles: along y = 0.1..0.5, then up x = 1.5..2.
L_SETS = [box(0.1, 2.0, 0.1, 0.5), box(1.5, 2.0, 0.1, 2.0)]
L_WAYPOINTS = np.array([[0.3, 0.3], [1.72, 0.32], [1.75, 1.8]])


def l_world(theta: float = 0.0) -> World:
    """A world whose free space contains the L corridor, start at (0.3, 0.3) heading ``theta``."""
    obstacles = (
        ConvexPolygon.from_vertices([[0.1, 0.62], [1.38, 0.62], [1.38, 2.3], [0.1, 2.3]]),
        ConvexPolygon.from_vertices([[2.12, 0.0], [2.5, 0.0], [2.5, 2.3], [2.12, 2.3]]),
    )
    return World(
        field_size=(2.5, 2.3),
        robot=Robot(),
        start=(0.3, 0.3, theta),
        goal=(1.75, 1.8),
        obstacles=obstacles,
        name="l-corridor",
        obstacle_ids=(0, 1),
    )


def random_world(n: int, seed: int, field: tuple[float, float] | None = None) -> World:
    """``n`` random convex obstacles (4-6 vertices, 0.12-0.25 m across), kept apart, start at
    the lower-left facing +x, goal at the upper-right; field scaled to the paper's density."""
    rng = np.random.default_rng(seed)
    if field is None:
        side = math.sqrt(n * AREA_PER_OBSTACLE / 1.5)
        field = (1.5**0.5 * side, side / 1.5**0.5)
    w, h = field
    robot = PAPER.robot
    start = (0.25, 0.25, 0.0)
    goal = (w - 0.25, h - 0.25)
    centres: list[np.ndarray] = []
    radii: list[float] = []
    obstacles: list[ConvexPolygon] = []
    tries = 0
    while len(obstacles) < n and tries < 200 * n:
        tries += 1
        c = rng.uniform([0.3, 0.3], [w - 0.3, h - 0.3])
        r = float(rng.uniform(0.12, 0.25))
        if min(np.hypot(*(c - start[:2])), np.hypot(*(c - goal))) < r + robot.radius + 0.05:
            continue
        if centres and np.any(
            np.hypot(*(np.asarray(centres) - c).T) < np.asarray(radii) + r + 2 * robot.radius
        ):
            continue
        k = int(rng.integers(4, 7))
        ang = np.linspace(0, 2 * np.pi, k, endpoint=False) + rng.uniform(0, np.pi)
        ang = ang + rng.uniform(-0.2, 0.2, k)
        obstacles.append(
            ConvexPolygon.from_vertices(c + r * np.column_stack([np.cos(ang), np.sin(ang)]))
        )
        centres.append(c)
        radii.append(r)
    return World(
        field_size=(float(w), float(h)),
        robot=robot,
        start=start,
        goal=goal,
        obstacles=tuple(obstacles),
        name=f"random-{n}-{seed}",
        obstacle_ids=tuple(range(len(obstacles))),
    )
