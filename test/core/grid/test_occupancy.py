"""Conservative rasterisation of robot-grown obstacles, and the cell <-> metre frame."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from hierplan.geometry import ConvexPolygon
from hierplan.grid import (
    GridFrame,
    GridQueryError,
    OccupancyGrid,
    grid_from_world,
    rasterize_obstacles,
)
from hierplan.world import load_world


def test_free_cells_keep_the_robot_clear() -> None:
    world = load_world("paper_unknown")
    grid, frame = grid_from_world(world)
    assert (grid.width, grid.height) == world.unknown.grid_cells  # type: ignore[union-attr]
    dx, dy = frame.cell_size
    obstacles = shapely.union_all([shapely.Polygon(p.vertices) for p in world.obstacles])
    r = world.robot.radius
    for j in range(grid.height):
        for i in range(grid.width):
            box = shapely.box(i * dx, j * dy, (i + 1) * dx, (j + 1) * dy)
            d = box.distance(obstacles)
            if not grid.blocked[j, i]:
                assert d > r, f"free cell ({i}, {j}) is {d} m from an obstacle"
                # ... and the robot stays on the field anywhere in a free cell.
                assert i * dx > r
                assert j * dy > r
                assert (i + 1) * dx < world.width - r
                assert (j + 1) * dy < world.height - r
            elif d <= r:
                continue  # blocked because it touches a grown obstacle
            else:
                assert min(i * dx, j * dy) <= r + 1e-9 or (
                    (i + 1) * dx >= world.width - r - 1e-9
                    or (j + 1) * dy >= world.height - r - 1e-9
                ), f"cell ({i}, {j}) blocked for no reason"


def test_touching_cell_is_blocked() -> None:
    frame = GridFrame(field_size=(1.0, 1.0), cells=(10, 10))
    # A square whose edge lies exactly 0.05 m (the radius) from cell column 5 (x >= 0.5).
    square = ConvexPolygon.from_vertices([[0.2, 0.2], [0.45, 0.2], [0.45, 0.45], [0.2, 0.45]])
    grid = rasterize_obstacles(frame, [square], 0.05, block_boundary=False)
    assert grid.blocked[3, 5]  # touches the grown square
    assert not grid.blocked[3, 6]
    assert grid.blocked[3, 3]  # inside
    assert not grid.blocked[9, 9]


def test_frame_conversions() -> None:
    frame = GridFrame(field_size=(2.0, 1.0), cells=(4, 2))
    assert frame.cell_size == (0.5, 0.5)
    assert frame.cell_of((0.0, 0.0)) == (0, 0)
    assert frame.cell_of((2.0, 1.0)) == (3, 1)  # the far edge maps inside
    assert frame.center((1, 1)) == (0.75, 0.75)
    with pytest.raises(GridQueryError, match="outside the field"):
        frame.cell_of((2.1, 0.5))
    with pytest.raises(GridQueryError, match="outside the field"):
        frame.cell_of((float("nan"), 0.5))


def test_bad_radius_and_grid() -> None:
    frame = GridFrame(field_size=(1.0, 1.0), cells=(4, 4))
    with pytest.raises(GridQueryError, match="robot radius"):
        rasterize_obstacles(frame, [], -1.0)
    empty = np.zeros((0, 3), bool)
    with pytest.raises(GridQueryError, match="non-empty 2-D"):
        OccupancyGrid(empty)
