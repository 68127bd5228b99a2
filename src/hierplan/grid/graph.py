"""The search graph of an occupancy grid, laid out for fast pure-Python search.

Cells are numbered row-major on a grid padded with one blocked cell on every side, so a
neighbour is ``n + offset`` with no bounds test. Each cell carries a move mask (bit ``k`` set
when move ``k`` is allowed) and :attr:`GridGraph.moves` maps a mask to the tuple of
``(offset, cost)`` pairs it allows: the hot loops of the searches iterate only over legal moves.

Moves: 4-connected (cost 1) or 8-connected (diagonals cost sqrt(2), allowed only when both
orthogonal neighbours are free, the Moving AI rule). Every move is symmetric, so successors
and predecessors coincide.

The searches use :data:`DIAG_COST` for a diagonal: sqrt(2) rounded *up* to a multiple of
2**-31 (1.1e-11 above it). Every sum of such costs (and of the octile heuristic, built from
the same two costs) below 2**22 cells is then exact in floating point, so a path's cost no
longer depends on the order in which its moves were added. With ``math.sqrt(2)`` two paths of
equal length in exact arithmetic came out a few ulps apart, which (a) randomised the
tie-breaking of all three searches among equally good vertices (A* dived far less straight
than its ``h`` tie-break intends) and (b) made LPA*/D* Lite lower an ``rhs`` by one ulp and
re-expand whole regions for nothing. Rounding up keeps the Euclidean heuristic consistent;
two paths whose true lengths differ keep their order as long as their numbers of diagonal
moves differ by fewer than about 170,000 (|a + b sqrt(2)| >= 0.35 / |b| for integers a, b),
and equal true lengths stay exactly equal. Lengths reported by the searches are therefore
within 1.1e-11 per diagonal of the true length (:meth:`GridGraph.path_length` uses sqrt(2)).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence

import numpy as np

from hierplan.grid.errors import GridQueryError
from hierplan.grid.occupancy import BoolArray, OccupancyGrid

__all__ = ["DIAG_COST", "HEURISTICS", "SQRT2", "GridGraph"]

SQRT2 = math.sqrt(2.0)
#: The diagonal move cost of the searches: sqrt(2) rounded up to a multiple of 2**-31 (see
#: the module docstring: exact, order-independent sums).
DIAG_COST = math.ceil(SQRT2 * 2.0**31) / 2.0**31

#: Heuristics by name; "manhattan" is admissible only on a 4-connected grid.
HEURISTICS = ("octile", "euclidean", "manhattan", "zero")

_ORTHO = ((1, 0), (0, 1), (-1, 0), (0, -1))
_DIAG = ((1, 1), (-1, 1), (-1, -1), (1, -1))


class GridGraph:
    """Padded, flat, mutable search graph of an occupancy grid.

    Args:
        grid: the occupancy grid (``blocked[row, col]``), copied.
        connectivity: 4 or 8.
        heuristic: one of :data:`HEURISTICS`; default octile (8-connected) or manhattan (4).

    Raises:
        GridQueryError: bad connectivity, unknown heuristic, or manhattan on an 8-connected grid
            (it overestimates diagonal moves and would break optimality).
    """

    def __init__(
        self, grid: OccupancyGrid | BoolArray, connectivity: int = 8, heuristic: str | None = None
    ) -> None:
        blocked = grid.blocked if isinstance(grid, OccupancyGrid) else np.asarray(grid, bool)
        if connectivity not in (4, 8):
            raise GridQueryError(f"connectivity must be 4 or 8, got {connectivity}")
        if heuristic is None:
            heuristic = "octile" if connectivity == 8 else "manhattan"
        if heuristic not in HEURISTICS:
            raise GridQueryError(
                f"unknown heuristic {heuristic!r} (choose from {', '.join(HEURISTICS)})"
            )
        if heuristic == "manhattan" and connectivity == 8:
            raise GridQueryError("the manhattan heuristic is not admissible on an 8-connected grid")
        self.connectivity = connectivity
        self.heuristic = heuristic
        h, w = blocked.shape
        self.width, self.height = int(w), int(h)
        self.stride: int = int(w) + 2
        stride = self.stride
        self.size: int = stride * (int(h) + 2)
        free = np.zeros((h + 2, w + 2), dtype=np.bool_)
        free[1:-1, 1:-1] = ~blocked
        dirs = _ORTHO + (_DIAG if connectivity == 8 else ())
        self._dirs = dirs
        self.offsets = tuple(dx + dy * stride for dx, dy in dirs)
        costs = tuple(1.0 if dx == 0 or dy == 0 else DIAG_COST for dx, dy in dirs)
        nd = len(dirs)
        #: moves[mask] -> ((offset, cost), ...) for every legal move in the mask.
        self.moves: tuple[tuple[tuple[int, float], ...], ...] = tuple(
            tuple((self.offsets[k], costs[k]) for k in range(nd) if (m >> k) & 1)
            for m in range(1 << nd)
        )
        # Orthogonal offsets each diagonal move needs free (no corner cutting).
        self._corner = tuple((dx, dy * stride) if dx and dy else (0, 0) for dx, dy in dirs)
        self._free: list[bool] = free.ravel().tolist()
        masks = self._masks(free).ravel()
        self.mask: list[int] = masks.tolist()
        #: The same move masks as a flat uint8 array (kept in sync by :meth:`set_cells`),
        #: read by the native kernels (:mod:`hierplan.grid.native`).
        self.mask_array: np.ndarray = np.ascontiguousarray(masks, dtype=np.uint8)
        #: Move costs in move order (cells), for the native kernels.
        self.costs: tuple[float, ...] = costs
        ys, xs = np.divmod(np.arange(self.size), stride)
        self.xs: list[int] = xs.tolist()
        self.ys: list[int] = ys.tolist()
        dx = np.arange(stride, dtype=np.float64)[:, None]
        dy = np.arange(h + 2, dtype=np.float64)[None, :]
        if heuristic == "octile":
            # (max - min) straight moves and min diagonals, summed exactly like a path.
            table = (np.maximum(dx, dy) - np.minimum(dx, dy)) + DIAG_COST * np.minimum(dx, dy)
        elif heuristic == "euclidean":
            table = np.hypot(dx, dy)
        elif heuristic == "manhattan":
            table = dx + dy
        else:
            table = np.zeros((stride, h + 2))
        self._htable: list[list[float]] = table.tolist()
        #: The heuristic table as a C-contiguous ``[|dx|, |dy|]`` array (native kernels).
        self.htable_array: np.ndarray = np.ascontiguousarray(table, dtype=np.float64)
        #: Cache of :mod:`hierplan.grid.native` for this graph (its ctypes view).
        self.native_view: object | None = None

    def _masks(self, free: BoolArray) -> np.ndarray:
        """Move masks of every padded cell, vectorised (blocked cells get mask 0)."""
        hp, wp = free.shape
        f2 = np.zeros((hp + 2, wp + 2), dtype=np.bool_)
        f2[1:-1, 1:-1] = free

        def shifted(dx: int, dy: int) -> BoolArray:
            return f2[1 + dy : 1 + dy + hp, 1 + dx : 1 + dx + wp]

        mask = np.zeros((hp, wp), dtype=np.int64)
        for k, (dx, dy) in enumerate(self._dirs):
            ok = free & shifted(dx, dy)
            if dx and dy:
                ok &= shifted(dx, 0) & shifted(0, dy)
            mask |= ok.astype(np.int64) << k
        return mask

    def _mask_at(self, n: int) -> int:
        free = self._free
        if not free[n]:
            return 0
        m = 0
        for k, off in enumerate(self.offsets):
            if free[n + off]:
                cx, cy = self._corner[k]
                if cx == 0 or (free[n + cx] and free[n + cy]):
                    m |= 1 << k
        return m

    # --- cells and nodes -------------------------------------------------------------------

    def node(self, cell: Sequence[int]) -> int:
        """Node number of ``cell = (col, row)``.

        Raises:
            GridQueryError: the cell is outside the grid.
        """
        x, y = int(cell[0]), int(cell[1])
        if not (0 <= x < self.width and 0 <= y < self.height):
            raise GridQueryError(
                f"cell ({x}, {y}) is outside the {self.width} x {self.height} grid"
            )
        return (y + 1) * self.stride + x + 1

    def cell(self, n: int) -> tuple[int, int]:
        """Cell ``(col, row)`` of node ``n``."""
        return (self.xs[n] - 1, self.ys[n] - 1)

    def is_free(self, cell: Sequence[int]) -> bool:
        """Whether the cell is currently passable in this graph."""
        return bool(self._free[self.node(cell)])

    def blocked_array(self) -> BoolArray:
        """The current ``blocked[row, col]`` array (a copy)."""
        f = np.asarray(self._free, dtype=np.bool_).reshape(self.height + 2, self.stride)
        return ~f[1:-1, 1:-1]

    def set_cells(self, cells: Iterable[Sequence[int]], blocked: bool) -> list[int]:
        """Mark cells blocked (or free) and return the nodes whose set of moves changed.

        Every move whose legality changes has both end cells among the returned nodes
        (a changed cell and its 8 neighbours), which is what the incremental searches need.

        Raises:
            GridQueryError: a cell is outside the grid.
        """
        touched: set[int] = set()
        stride = self.stride
        for c in cells:
            n = self.node(c)
            if self._free[n] == (not blocked):
                continue
            self._free[n] = not blocked
            for dy in (-stride, 0, stride):
                for dx in (-1, 0, 1):
                    touched.add(n + dy + dx)
        changed: list[int] = []
        for n in sorted(touched):
            if not (1 <= self.xs[n] <= self.width and 1 <= self.ys[n] <= self.height):
                continue  # the padding ring never changes
            m = self._mask_at(n)
            if m != self.mask[n]:
                self.mask[n] = m
                self.mask_array[n] = m
                changed.append(n)
        return changed

    # --- heuristics and paths --------------------------------------------------------------

    def heuristic_tables(self, target: int) -> tuple[list[list[float]], list[int]]:
        """Per-target lookup tables: ``h(n) = rows[xs[n]][cols[ys[n]]]`` (cells)."""
        tx, ty = self.xs[target], self.ys[target]
        rows = [self._htable[abs(x - tx)] for x in range(self.stride)]
        cols = [abs(y - ty) for y in range(self.height + 2)]
        return rows, cols

    def h(self, a: int, b: int) -> float:
        """Heuristic distance (cells) between nodes ``a`` and ``b``."""
        return self._htable[abs(self.xs[a] - self.xs[b])][abs(self.ys[a] - self.ys[b])]

    def path_cells(self, nodes: Sequence[int]) -> list[tuple[int, int]]:
        """Cells of a node path."""
        return [(self.xs[n] - 1, self.ys[n] - 1) for n in nodes]

    @staticmethod
    def _moves_of(cells: Sequence[Sequence[int]]) -> tuple[int, int]:
        straight = diag = 0
        for a, b in itertools.pairwise(cells):
            if a[0] != b[0] and a[1] != b[1]:
                diag += 1
            else:
                straight += 1
        return straight, diag

    @staticmethod
    def path_length(cells: Sequence[Sequence[int]]) -> float:
        """Length (cells) of a path of cells: 1 per straight, sqrt(2) per diagonal move."""
        straight, diag = GridGraph._moves_of(cells)
        return straight + diag * SQRT2

    @staticmethod
    def path_cost(cells: Sequence[Sequence[int]]) -> float:
        """Cost of a path as the searches count it (:data:`DIAG_COST` per diagonal): exactly
        the ``length`` a search reports for that path (within 1.1e-11 per diagonal of
        :meth:`path_length`)."""
        straight, diag = GridGraph._moves_of(cells)
        return straight + diag * DIAG_COST
