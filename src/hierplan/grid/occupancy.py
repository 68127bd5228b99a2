"""Occupancy grids: from a Moving AI map or by conservative rasterisation of obstacle polygons.

A grid is ``blocked[row, col]`` (numpy bool). Cells are addressed as ``(x, y) = (col, row)``.
For a Moving AI map row 0 is the top line of the file (cell (0, 0) is the upper-left). For a
grid built from a world, row ``j`` covers ``y`` in ``[j * dy, (j + 1) * dy]`` metres (row 0 at
``y = 0``, frame ``map``), column ``i`` covers ``x`` in ``[i * dx, (i + 1) * dx]``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from hierplan.geometry import ConvexPolygon
from hierplan.grid.errors import GridQueryError
from hierplan.world import World

__all__ = [
    "GridFrame",
    "OccupancyGrid",
    "grid_from_world",
    "rasterize_obstacles",
    "rasterize_window",
]

BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class OccupancyGrid:
    """A rectangular occupancy grid: ``blocked[row, col]`` is True for an impassable cell."""

    blocked: BoolArray

    def __post_init__(self) -> None:
        b = np.asarray(self.blocked, dtype=np.bool_)
        if b.ndim != 2 or b.shape[0] < 1 or b.shape[1] < 1:
            raise GridQueryError(f"an occupancy grid must be a non-empty 2-D array, got {b.shape}")
        object.__setattr__(self, "blocked", b)

    @property
    def width(self) -> int:
        """Number of columns (cells along x)."""
        return int(self.blocked.shape[1])

    @property
    def height(self) -> int:
        """Number of rows (cells along y)."""
        return int(self.blocked.shape[0])

    def inside(self, cell: Sequence[int]) -> bool:
        """Whether ``cell = (col, row)`` lies on the grid."""
        x, y = int(cell[0]), int(cell[1])
        return 0 <= x < self.width and 0 <= y < self.height

    def is_free(self, cell: Sequence[int]) -> bool:
        """Whether ``cell = (col, row)`` is on the grid and passable."""
        return self.inside(cell) and not bool(self.blocked[int(cell[1]), int(cell[0])])

    def check_free(self, cell: Sequence[int], label: str) -> tuple[int, int]:
        """Return ``cell`` as an int pair after checking it is on the grid and free.

        Raises:
            GridQueryError: the cell is outside the grid or blocked (the message uses ``label``).
        """
        x, y = int(cell[0]), int(cell[1])
        if not self.inside((x, y)):
            raise GridQueryError(
                f"{label} cell ({x}, {y}) is outside the {self.width} x {self.height} grid"
            )
        if self.blocked[y, x]:
            raise GridQueryError(f"{label} cell ({x}, {y}) is blocked")
        return x, y


@dataclass(frozen=True)
class GridFrame:
    """Where a grid lies in the ``map`` frame: ``nx`` x ``ny`` cells over ``[0, w] x [0, h]`` m."""

    field_size: tuple[float, float]
    cells: tuple[int, int]

    @property
    def cell_size(self) -> tuple[float, float]:
        """Cell width and height (m)."""
        return (self.field_size[0] / self.cells[0], self.field_size[1] / self.cells[1])

    def cell_of(self, point: Sequence[float]) -> tuple[int, int]:
        """The cell ``(col, row)`` containing ``point`` (m); points on the far edge map inside.

        Raises:
            GridQueryError: the point is not finite or lies outside the field.
        """
        x, y = float(point[0]), float(point[1])
        w, h = self.field_size
        if not (math.isfinite(x) and math.isfinite(y)) or not (0 <= x <= w and 0 <= y <= h):
            raise GridQueryError(f"point ({x}, {y}) m is outside the field [0, {w}] x [0, {h}]")
        dx, dy = self.cell_size
        return (min(int(x // dx), self.cells[0] - 1), min(int(y // dy), self.cells[1] - 1))

    def center(self, cell: Sequence[int]) -> tuple[float, float]:
        """Centre (m) of ``cell = (col, row)``."""
        dx, dy = self.cell_size
        return ((int(cell[0]) + 0.5) * dx, (int(cell[1]) + 0.5) * dy)


def rasterize_obstacles(
    frame: GridFrame,
    obstacles: Sequence[ConvexPolygon],
    robot_radius: float,
    *,
    block_boundary: bool = True,
) -> OccupancyGrid:
    """Conservative rasterisation of the obstacles grown by the robot radius.

    A cell (a closed square) is blocked when any point of it lies within ``robot_radius`` metres
    of an obstacle, so a robot centred anywhere in a free cell touches no obstacle. The distance
    test is exact (no polygonal approximation of the grown disc). With ``block_boundary`` the
    band within ``robot_radius`` of the field edge is blocked too (the robot stays on the field).

    Raises:
        GridQueryError: a negative or non-finite radius.
    """
    nx, ny = frame.cells
    window = rasterize_window(
        frame, obstacles, robot_radius, (0, 0, nx, ny), block_boundary=block_boundary
    )
    return OccupancyGrid(window)


def rasterize_window(
    frame: GridFrame,
    obstacles: Sequence[ConvexPolygon],
    robot_radius: float,
    window: tuple[int, int, int, int],
    *,
    block_boundary: bool = True,
) -> BoolArray:
    """:func:`rasterize_obstacles` for the cells ``x0 <= col < x1``, ``y0 <= row < y1`` only.

    ``window = (x0, y0, x1, y1)``; returns ``blocked[row - y0, col - x0]``.

    Raises:
        GridQueryError: a negative or non-finite radius, or a window outside the grid.
    """
    r = float(robot_radius)
    if not math.isfinite(r) or r < 0:
        raise GridQueryError(f"robot radius must be finite and >= 0, got {robot_radius}")
    x0, y0, x1, y1 = (int(v) for v in window)
    nx, ny = frame.cells
    if not (0 <= x0 < x1 <= nx and 0 <= y0 < y1 <= ny):
        raise GridQueryError(f"window {window} is not inside the {nx} x {ny} grid")
    dx, dy = frame.cell_size
    ii, jj = np.meshgrid(np.arange(x0, x1), np.arange(y0, y1))  # [row, col]
    bx0, by0 = ii * dx, jj * dy
    bx1, by1 = bx0 + dx, by0 + dy
    blocked = np.zeros(ii.shape, dtype=np.bool_)
    # A tiny slack makes "touching" robust to rounding of the cell corners.
    slack = 1e-12 * max(frame.field_size)
    if obstacles:
        boxes = shapely.box(bx0, by0, bx1, by1)
        area = shapely.box(x0 * dx - r, y0 * dy - r, x1 * dx + r, y1 * dy + r)
        for poly in obstacles:
            shp = shapely.Polygon(poly.vertices)
            if shapely.intersects(area, shp):  # skip obstacles too far from the window
                blocked |= shapely.distance(boxes, shp) <= r + slack
    if block_boundary and r > 0:
        w, h = frame.field_size
        blocked |= (bx0 <= r + slack) | (by0 <= r + slack)
        blocked |= (bx1 >= w - r - slack) | (by1 >= h - r - slack)
    return blocked


def grid_from_world(
    world: World, cells: tuple[int, int] | None = None
) -> tuple[OccupancyGrid, GridFrame]:
    """Rasterise a world: ``cells`` (default ``world.unknown.grid_cells``, else 50 x 50).

    Obstacles are grown by the robot radius and rasterised conservatively, the band within the
    radius of the field edge is blocked (see :func:`rasterize_obstacles`).

    Raises:
        GridQueryError: fewer than 2 cells along an axis.
    """
    if cells is None:
        cells = world.unknown.grid_cells if world.unknown is not None else (50, 50)
    nx, ny = int(cells[0]), int(cells[1])
    if nx < 2 or ny < 2:
        raise GridQueryError(f"a world grid needs at least 2 x 2 cells, got {nx} x {ny}")
    frame = GridFrame(field_size=world.field_size, cells=(nx, ny))
    return rasterize_obstacles(frame, world.obstacles, world.robot.radius), frame
