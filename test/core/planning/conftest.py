"""Hypothesis strategies for planning tests: random convex obstacles and random worlds."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from hierplan.geometry import ConvexPolygon
from hierplan.world import Robot, World


@st.composite
def convex_polygons(
    draw: st.DrawFn, centre_box: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)
) -> ConvexPolygon:
    """A convex polygon: 3..7 vertices on a circle at random angles (well separated)."""
    x0, y0, x1, y1 = centre_box
    cx = draw(st.floats(x0, x1))
    cy = draw(st.floats(y0, y1))
    r = draw(st.floats(0.05, 0.35))
    k = draw(st.integers(3, 7))
    gaps = draw(st.lists(st.floats(0.3, 1.0), min_size=k, max_size=k))
    phase = draw(st.floats(0.0, 2 * math.pi))
    ang = phase + 2 * math.pi * np.cumsum(gaps) / sum(gaps)
    v = np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang)])
    return ConvexPolygon.from_vertices(v)


@st.composite
def worlds(draw: st.DrawFn, max_obstacles: int = 8) -> World:
    """A random world whose start and goal are clear of every obstacle (exact disc test)."""
    w = draw(st.floats(1.5, 4.0))
    h = draw(st.floats(1.5, 3.0))
    radius = draw(st.floats(0.03, 0.12))
    n = draw(st.integers(0, max_obstacles))
    obstacles = tuple(draw(convex_polygons((0.2, 0.2, w - 0.2, h - 0.2))) for _ in range(n))
    margin = radius + 1e-3
    start = (draw(st.floats(margin, w - margin)), draw(st.floats(margin, h - margin)), 0.0)
    goal = (draw(st.floats(margin, w - margin)), draw(st.floats(margin, h - margin)))
    world = World(
        field_size=(w, h),
        robot=Robot(radius=radius),
        start=start,
        goal=goal,
        obstacles=obstacles,
        name="random",
        obstacle_ids=tuple(range(n)),
    )
    # Reject worlds where start or goal are in collision: those are tested separately.
    from hypothesis import assume

    assume(not world.collisions())
    return world
