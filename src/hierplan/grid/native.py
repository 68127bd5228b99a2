"""ctypes wrapper of the native (C) A*, LPA* and D* Lite kernels in ``_native/gridsearch.c``.

The kernels run on the flat arrays of :class:`~hierplan.grid.graph.GridGraph` (``mask_array``,
``htable_array``, the move offsets and costs) and, for the incremental searches, on numpy
arrays owned by the Python objects here (``g``, ``rhs``, keys, an indexed heap), passed by
pointer with ``ndarray.ctypes``. They mirror :mod:`hierplan.grid.search` decision for decision:
same lengths, same paths, same expansion counts.

The shared library ``_native/libgridsearch.so`` is built by ``scripts/setup.sh`` (``cc -O2``).
:func:`resolve_backend` picks ``"native"`` when it loads and ``"python"`` otherwise for
``backend="auto"``; ``backend="native"`` without the library raises :class:`GridError`.
"""

from __future__ import annotations

import ctypes
import math
import threading
from pathlib import Path
from typing import Any

import numpy as np

from hierplan.grid.errors import GridError, GridQueryError
from hierplan.grid.graph import GridGraph

__all__ = [
    "ABI_VERSION",
    "BACKENDS",
    "LIBRARY_PATH",
    "NativeDStarLite",
    "NativeLPAStar",
    "available",
    "load_library",
    "native_astar",
    "prepare",
    "resolve_backend",
]

#: Backend names accepted by the search API, the exploration and the CLI.
BACKENDS = ("auto", "native", "python")
#: The ABI version the kernels must report (bumped with every change of the C structs).
ABI_VERSION = 4
#: Where the shared library is looked for (tests point it elsewhere).
LIBRARY_PATH = Path(__file__).resolve().parent / "_native" / "libgridsearch.so"

_i32p = ctypes.POINTER(ctypes.c_int32)
_f64p = ctypes.POINTER(ctypes.c_double)


class _Graph(ctypes.Structure):
    _fields_ = [
        ("n", ctypes.c_int32),
        ("stride", ctypes.c_int32),
        ("hcols", ctypes.c_int32),
        ("nd", ctypes.c_int32),
        ("off", _i32p),
        ("cost", _f64p),
        ("mask", ctypes.POINTER(ctypes.c_uint8)),
        ("htable", _f64p),
    ]


class _Entry(ctypes.Structure):
    _fields_ = [
        ("f", ctypes.c_double),
        ("h", ctypes.c_double),
        ("v", ctypes.c_int32),
        ("_pad", ctypes.c_int32),
    ]


class _AstarScratch(ctypes.Structure):
    _fields_ = [
        ("g", _f64p),
        ("parent", _i32p),
        ("pos", _i32p),
        ("seen", ctypes.POINTER(ctypes.c_uint32)),
        ("heap", ctypes.POINTER(_Entry)),
        ("sid", ctypes.c_uint32),
        ("_pad", ctypes.c_int32),
    ]


class _Lpa(ctypes.Structure):
    _fields_ = [
        ("g", _f64p),
        ("rhs", _f64p),
        ("k1", _f64p),
        ("k2", _f64p),
        ("heap_u", _i32p),
        ("heap_o", _i32p),
        ("pos", _i32p),
        ("cls", ctypes.POINTER(ctypes.c_uint8)),
        ("len_u", ctypes.c_int32),
        ("len_o", ctypes.c_int32),
        ("source", ctypes.c_int32),
        ("target", ctypes.c_int32),
        ("km", ctypes.c_double),
        ("expansions", ctypes.c_int64),
    ]


# Loaded libraries (or the error met) by path, so a missing library is reported every time.
_cache: dict[Path, ctypes.CDLL | GridError] = {}


def _declare(lib: ctypes.CDLL) -> None:
    gp, lp = ctypes.POINTER(_Graph), ctypes.POINTER(_Lpa)
    sigs: dict[str, tuple[Any, list[Any]]] = {
        "gs_abi_version": (ctypes.c_int, []),
        "gs_astar": (
            ctypes.c_int,
            [
                gp,
                ctypes.POINTER(_AstarScratch),
                ctypes.c_int32,
                ctypes.c_int32,
                _i32p,
                _i32p,
                _f64p,
                ctypes.POINTER(ctypes.c_int64),
            ],
        ),
        "gs_lpa_update_nodes": (None, [gp, lp, _i32p, ctypes.c_int32]),
        "gs_lpa_rekey": (None, [gp, lp]),
        "gs_lpa_compute": (ctypes.c_int64, [gp, lp]),
        "gs_next_node": (ctypes.c_int32, [gp, _f64p, ctypes.c_int32]),
        "gs_lpa_path": (ctypes.c_int32, [gp, lp, _i32p, ctypes.c_int32]),
        "gs_lpa_replan": (
            ctypes.c_int32,
            [
                gp,
                lp,
                ctypes.c_int32,
                ctypes.c_int32,
                _i32p,
                ctypes.c_int32,
                _i32p,
                ctypes.c_int32,
                ctypes.POINTER(ctypes.c_int64),
            ],
        ),
    }
    for name, (res, args) in sigs.items():
        fn = getattr(lib, name)
        fn.restype = res
        fn.argtypes = args


def load_library(path: Path | None = None) -> ctypes.CDLL:
    """The loaded kernel library (default :data:`LIBRARY_PATH`).

    Raises:
        GridError: the library is missing, older than ``gridsearch.c`` beside it, does not
            load, or has another ABI version (the message says how to build it).
    """
    p = LIBRARY_PATH if path is None else Path(path)
    hit = _cache.get(p)
    if isinstance(hit, ctypes.CDLL):
        return hit
    if hit is not None:
        raise hit
    err: GridError | None = None
    src = p.with_name("gridsearch.c")
    if not p.is_file():
        err = GridError(
            f"native grid search library not found at {p}; build it with "
            "`bash scripts/setup.sh` (needs a C compiler) or use backend='python'"
        )
    elif src.is_file() and src.stat().st_mtime > p.stat().st_mtime:
        # A library older than its source would run old code behind a matching ABI number.
        err = GridError(
            f"native grid search library {p} is older than {src.name}; rebuild it with "
            "`bash scripts/setup.sh` or use backend='python'"
        )
    else:
        try:
            lib = ctypes.CDLL(str(p))
            _declare(lib)
            version = lib.gs_abi_version()
        except (OSError, AttributeError) as exc:
            err = GridError(f"native grid search library {p} does not load: {exc}")
        else:
            if version != ABI_VERSION:
                err = GridError(
                    f"native grid search library {p} has ABI version {version}, expected "
                    f"{ABI_VERSION}; rebuild it with `bash scripts/setup.sh`"
                )
            else:
                _cache[p] = lib
                return lib
    _cache[p] = err
    raise err


def available() -> bool:
    """Whether the native kernels load."""
    try:
        load_library()
    except GridError:
        return False
    return True


def resolve_backend(backend: str) -> str:
    """``"native"`` or ``"python"`` for a requested backend (see :data:`BACKENDS`).

    Raises:
        GridQueryError: unknown backend name.
        GridError: ``"native"`` requested but the library is missing or broken.
    """
    if backend == "python":
        return "python"
    if backend == "native":
        load_library()
        return "native"
    if backend == "auto":
        return "native" if available() else "python"
    raise GridQueryError(f"unknown backend {backend!r} (choose from {', '.join(BACKENDS)})")


class _View:
    """The ctypes view of a graph's arrays (kept alive together with the arrays)."""

    def __init__(self, graph: GridGraph) -> None:
        if graph.size >= 2**31 - 1:
            raise GridQueryError(f"grid of {graph.size} cells is too large for the native kernels")
        self.lib = load_library()
        self.off = np.ascontiguousarray(graph.offsets, dtype=np.int32)
        self.cost = np.ascontiguousarray(graph.costs, dtype=np.float64)
        self.mask = graph.mask_array  # shared with the graph: set_cells updates it in place
        self.htable = graph.htable_array
        self.struct = _Graph(
            graph.size,
            graph.stride,
            self.htable.shape[1],
            len(graph.offsets),
            self.off.ctypes.data_as(_i32p),
            self.cost.ctypes.data_as(_f64p),
            self.mask.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8)),
            self.htable.ctypes.data_as(_f64p),
        )
        self.ref = ctypes.byref(self.struct)
        # A*'s scratch memory, reused by every search on this graph (ctypes releases the GIL
        # during a call, so a lock keeps two threads off the same scratch).
        n = graph.size
        self.a_g = np.empty(n, dtype=np.float64)
        self.a_parent = np.empty(n, dtype=np.int32)
        self.a_pos = np.empty(n, dtype=np.int32)
        self.a_seen = np.zeros(n, dtype=np.uint32)
        self.a_heap = (_Entry * n)()
        self.a_path = np.empty(n, dtype=np.int32)
        self.scratch = _AstarScratch(
            self.a_g.ctypes.data_as(_f64p),
            self.a_parent.ctypes.data_as(_i32p),
            self.a_pos.ctypes.data_as(_i32p),
            self.a_seen.ctypes.data_as(ctypes.POINTER(ctypes.c_uint32)),
            self.a_heap,
            0,
            0,
        )
        # The out-arguments of gs_astar, built once: a small search costs a few microseconds,
        # so per-call ctypes object creation would be a large share of it.
        self.a_path_p = self.a_path.ctypes.data_as(_i32p)
        self.a_n = ctypes.c_int32(0)
        self.a_len = ctypes.c_double(math.inf)
        self.a_exp = ctypes.c_int64(0)
        self.a_args = (
            ctypes.byref(self.scratch),
            self.a_path_p,
            ctypes.byref(self.a_n),
            ctypes.byref(self.a_len),
            ctypes.byref(self.a_exp),
        )
        self.lock = threading.Lock()
        # The cell of every node, built once: a path then becomes a list of these shared
        # tuples without creating new objects per search (the padding ring maps to -1 / w).
        xs = list(range(-1, graph.stride - 1))
        self.cells: list[tuple[int, int]] = [
            (x, y) for y in range(-1, graph.size // graph.stride - 1) for x in xs
        ]

    def __deepcopy__(self, memo: dict[int, Any]) -> None:
        # ctypes pointers cannot be copied meaningfully: a copied graph builds its own view.
        return None

    def __reduce__(self) -> tuple[Any, tuple[()]]:
        return (_no_view, ())


def _no_view() -> None:
    """What a pickled view unpickles to (the graph rebuilds it on its next native search)."""
    return None


def _view(graph: GridGraph) -> _View:
    v = graph.native_view
    # A copied graph carries the view of its original (pointers into the original's arrays):
    # the identity test sends it to a view of its own.
    if not isinstance(v, _View) or v.mask is not graph.mask_array:
        v = _View(graph)
        graph.native_view = v
    return v


def _cells(view: _View, nodes: np.ndarray) -> list[tuple[int, int]]:
    """Cells ``(col, row)`` of a node array (``GridGraph.path_cells`` from the cell table)."""
    return list(map(view.cells.__getitem__, nodes.tolist()))


def prepare(graph: GridGraph) -> None:
    """Set up the native view of ``graph`` now (else the first search does it).

    Raises:
        GridError: the native library is missing.
    """
    _view(graph)


def native_astar(
    graph: GridGraph, s: int, t: int
) -> tuple[list[tuple[int, int]] | None, float, int]:
    """A* between nodes ``s`` and ``t`` in C: (cell path or None, length in cells, expansions).

    Raises:
        GridError: the library is missing.
    """
    v = _view(graph)
    scratch, path_p, n_ref, len_ref, exp_ref = v.a_args
    with v.lock:
        rc = v.lib.gs_astar(v.ref, scratch, s, t, path_p, n_ref, len_ref, exp_ref)
        cells = _cells(v, v.a_path[: v.a_n.value]) if rc == 1 else None
        exp = int(v.a_exp.value)
        length = float(v.a_len.value)
    if cells is None:
        return None, math.inf, exp
    return cells, length, exp


class NativeLPAStar:
    """Lifelong Planning A* with the hot loops in C; the interface of :class:`LPAStar`.

    ``g`` and ``rhs`` are numpy arrays (cost-to-source, cells) instead of lists. The state
    lives in C-visible memory, so the object cannot be copied or pickled (``GridError``).

    Args:
        graph: the search graph; its cells may change between calls (see :meth:`update_nodes`).
        source: the cell searched from (``rhs = 0``).
        target: the cell searched to (the heuristic points at it).

    Raises:
        GridQueryError: source or target outside the grid.
        GridError: the native library is missing.
    """

    _uses_km = False

    def __init__(self, graph: GridGraph, source: tuple[int, int], target: tuple[int, int]) -> None:
        self.graph = graph
        self._v = _view(graph)
        n = graph.size
        src, tgt = graph.node(source), graph.node(target)
        self.g = np.full(n, math.inf)
        self.rhs = np.full(n, math.inf)
        self._k1 = np.zeros(n)
        self._k2 = np.zeros(n)
        self._heap_u = np.zeros(n, dtype=np.int32)
        self._heap_o = np.zeros(n, dtype=np.int32)
        self._pos = np.full(n, -1, dtype=np.int32)
        self._cls = np.zeros(n, dtype=np.uint8)
        self._path = np.empty(n, dtype=np.int32)
        self._path_p = self._path.ctypes.data_as(_i32p)
        # Changed vertices are copied here for the kernels (grown when a batch is larger).
        self._nodes_buf: Any = (ctypes.c_int32 * 256)()
        self._exp_out = ctypes.c_int64(0)
        self._exp_ref = ctypes.byref(self._exp_out)
        self._st = _Lpa(
            self.g.ctypes.data_as(_f64p),
            self.rhs.ctypes.data_as(_f64p),
            self._k1.ctypes.data_as(_f64p),
            self._k2.ctypes.data_as(_f64p),
            self._heap_u.ctypes.data_as(_i32p),
            self._heap_o.ctypes.data_as(_i32p),
            self._pos.ctypes.data_as(_i32p),
            self._cls.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8)),
            0,
            0,
            src,
            tgt,
            0.0,
            0,
        )
        self._ref = ctypes.byref(self._st)
        self.rhs[src] = 0.0
        self.update_nodes([src])

    def __reduce__(self) -> tuple[Any, ...]:
        raise GridError(f"a {type(self).__name__} cannot be copied or pickled")

    # The search endpoints and counters live in the C struct.
    @property
    def source(self) -> int:
        """Node searched from."""
        return int(self._st.source)

    @property
    def target(self) -> int:
        """Node searched to."""
        return int(self._st.target)

    @property
    def km(self) -> float:
        """Key modifier (cells; always 0 for LPA*)."""
        return float(self._st.km)

    @property
    def expansions(self) -> int:
        """Total vertex expansions over every :meth:`compute` call."""
        return int(self._st.expansions)

    def update_nodes(self, nodes: list[int]) -> None:
        """Repair the vertices whose moves changed (as returned by ``GridGraph.set_cells``)."""
        if not nodes:
            return
        self._v.lib.gs_lpa_update_nodes(self._v.ref, self._ref, self._nodes(nodes), len(nodes))

    def _nodes(self, nodes: list[int]) -> Any:
        """``nodes`` in the reused int32 buffer (a ctypes array, passed as a pointer)."""
        k = len(nodes)
        if k > len(self._nodes_buf):
            self._nodes_buf = (ctypes.c_int32 * max(k, 2 * len(self._nodes_buf)))()
        self._nodes_buf[:k] = nodes
        return self._nodes_buf

    def replan(self, target: tuple[int, int], nodes: list[int]) -> list[tuple[int, int]] | None:
        """Move the target, repair ``nodes``, search; the cells target -> source (None: no path).

        The same steps as :meth:`set_target`, :meth:`update_nodes`, :meth:`compute` and
        :meth:`path_cells_to_source`, in one kernel call.

        Raises:
            GridQueryError: the cell is outside the grid.
        """
        t = self.graph.node(target)
        k = len(nodes)
        n = self._v.lib.gs_lpa_replan(
            self._v.ref,
            self._ref,
            t,
            1 if self._uses_km else 0,
            self._nodes(nodes) if k else None,
            k,
            self._path_p,
            len(self._path),
            self._exp_ref,
        )
        return None if n < 0 else _cells(self._v, self._path[:n])

    def set_target(self, target: tuple[int, int]) -> None:
        """Move the target (the robot); the open list is re-keyed for the new heuristic.

        Raises:
            GridQueryError: the cell is outside the grid.
        """
        t = self.graph.node(target)
        if t == self._st.target:
            return
        self._st.target = t
        self._v.lib.gs_lpa_rekey(self._v.ref, self._ref)

    def compute(self) -> int:
        """Expand inconsistent vertices until the target's cost is exact; returns expansions."""
        return int(self._v.lib.gs_lpa_compute(self._v.ref, self._ref))

    @property
    def cost(self) -> float:
        """Current cost (cells) between source and target (inf when unreachable)."""
        return float(self.g[self._st.target])

    def next_node(self, u: int) -> int:
        """Neighbour of ``u`` one step closer to the source (argmin of ``c + g``), or -1."""
        return int(self._v.lib.gs_next_node(self._v.ref, self._st.g, u))

    def _trace(self) -> int:
        n: int = self._v.lib.gs_lpa_path(self._v.ref, self._ref, self._path_p, len(self._path))
        return n

    def path_to_source(self) -> list[int] | None:
        """Nodes from the target to the source along the current g values (None: no path)."""
        n = self._trace()
        if n < 0:
            return None
        nodes: list[int] = self._path[:n].tolist()
        return nodes

    def path_cells_to_source(self) -> list[tuple[int, int]] | None:
        """Cells ``(col, row)`` from the target to the source (None: no path)."""
        n = self._trace()
        return None if n < 0 else _cells(self._v, self._path[:n])


class NativeDStarLite(NativeLPAStar):
    """D* Lite with the hot loops in C; the interface of :class:`DStarLite`.

    Args:
        graph: the search graph.
        robot: the robot's cell (the search target).
        goal: the goal cell (the search source).
    """

    _uses_km = True

    def __init__(self, graph: GridGraph, robot: tuple[int, int], goal: tuple[int, int]) -> None:
        super().__init__(graph, source=goal, target=robot)

    def set_target(self, target: tuple[int, int]) -> None:
        """Move the robot to ``target``: ``km += h(last, target)``, no re-keying."""
        t = self.graph.node(target)
        if t == self._st.target:
            return
        self._st.km = self._st.km + self.graph.h(self._st.target, t)
        self._st.target = t
