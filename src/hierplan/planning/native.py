"""ctypes wrapper of the native (C) kernels of the planner in ``_native/planning.c``.

:func:`inflated_sets` runs :func:`hierplan.planning.feasible.feasible_sets_inflated`'s
construction in C, decision for decision (same splits, same nearest-first cuts, same halving of
thin strips, same overlap check); numpy's per-call overhead on arrays of a dozen vertices made
the Python version cost ~15 ms on the paper's map.

The shared library ``_native/libplanning.so`` is built by ``scripts/setup.sh`` (``cc -O2``,
ISO C99). :func:`available` says whether it loads; callers fall back to the Python version when
it does not.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hierplan.planning.errors import PlanningError

__all__ = [
    "ABI_VERSION",
    "LIBRARY_PATH",
    "available",
    "grown_arrays",
    "inflated_sets",
    "load_library",
    "search_funnel",
]

#: The ABI version the library must report (bumped with every change of a C signature).
ABI_VERSION = 1
#: Where the shared library is looked for.
LIBRARY_PATH = Path(__file__).resolve().parent / "_native" / "libplanning.so"

FloatArray = NDArray[np.float64]

_f64p = ctypes.POINTER(ctypes.c_double)
_i32p = ctypes.POINTER(ctypes.c_int32)

_HP_OK, _HP_ENTERS, _HP_NO_LINE, _HP_DEGENERATE, _HP_OVERLAP = 0, 1, 2, 3, 4
_HP_CAPACITY, _HP_NOMEM = -1, -2

_lock = threading.Lock()
_loaded: dict[Path, ctypes.CDLL | str] = {}


def load_library(path: Path | None = None) -> ctypes.CDLL:
    """The loaded kernel library (default :data:`LIBRARY_PATH`).

    Raises:
        PlanningError: the library is missing, older than ``planning.c`` beside it, does not
            load, or reports another ABI version (the message says how to build it).
    """
    p = LIBRARY_PATH if path is None else path
    with _lock:
        hit = _loaded.get(p)
        if hit is None:
            hit = _load(p)
            _loaded[p] = hit
    if isinstance(hit, str):
        raise PlanningError(hit)
    return hit


def _load(p: Path) -> ctypes.CDLL | str:
    src = p.parent / "planning.c"
    build = "run `make setup` (scripts/setup.sh compiles it)"
    if not p.is_file():
        return f"native planning kernels not built: {p} is missing; {build}"
    if src.is_file() and src.stat().st_mtime > p.stat().st_mtime:
        return f"native planning kernels are stale: {src.name} is newer than {p.name}; {build}"
    try:
        lib = ctypes.CDLL(str(p))
    except OSError as exc:
        return f"native planning kernels do not load ({exc}); {build}"
    lib.hp_abi_version.restype = ctypes.c_int
    lib.hp_abi_version.argtypes = []
    version = int(lib.hp_abi_version())
    if version != ABI_VERSION:
        return f"native planning kernels have ABI {version}, expected {ABI_VERSION}; {build}"
    f = lib.hp_inflated_sets
    f.restype = ctypes.c_int
    f.argtypes = [
        _f64p,  # waypoints
        ctypes.c_int,
        _f64p,  # box
        _f64p,  # grown vertices
        _i32p,  # offsets
        ctypes.c_int,
        ctypes.c_double,  # min_overlap
        ctypes.c_double,  # tol
        ctypes.c_double,  # split_gap
        ctypes.c_double,  # min_width
        ctypes.c_int,  # max_sets
        ctypes.c_int,  # max_verts
        _i32p,  # set sizes
        _f64p,  # set vertices
        _i32p,  # n_sets
        _i32p,  # err_i
        _f64p,  # err_xy
    ]
    g = lib.hp_search_funnel
    g.restype = ctypes.c_int
    g.argtypes = [
        _f64p,  # corners (T, 3, 2)
        _i32p,  # neighbours (T, 3)
        ctypes.c_int,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_double,
        ctypes.c_int,  # t_start
        ctypes.c_int,  # t_goal
        ctypes.c_int,  # certify
        ctypes.c_int,  # max_goal_evaluations
        ctypes.c_double,  # heuristic_weight
        ctypes.c_int,  # cap
        _i32p,  # channel
        _i32p,  # n_channel
        _f64p,  # path
        _i32p,  # n_path
        _f64p,  # length
        ctypes.POINTER(ctypes.c_long),  # expanded
    ]
    return lib


def available() -> bool:
    """Whether the native kernels load."""
    try:
        load_library()
    except PlanningError:
        return False
    return True


def _ptr(a: NDArray[np.generic], kind: type[ctypes._Pointer]) -> ctypes._Pointer:  # type: ignore[type-arg]
    return a.ctypes.data_as(kind)


def inflated_sets(
    waypoints: FloatArray,
    box: tuple[float, float, float, float],
    vertices: FloatArray,
    offsets: NDArray[np.int32],
    min_overlap: float,
    tol: float,
    split_gap: float,
    min_width: float,
) -> list[FloatArray]:
    """The inflated sets' ccw vertex arrays (see :func:`feasible_sets_inflated`).

    Args:
        waypoints: (n, 2), n >= 2, consecutive points distinct.
        box: the shrunk field (xmin, ymin, xmax, ymax).
        vertices: (V, 2) every grown obstacle's vertices, concatenated.
        offsets: (n_obs + 1,) where each obstacle starts in ``vertices`` (fewer than 3
            vertices: no obstacle).

    Raises:
        PlanningError: as :func:`feasible_sets_inflated`, or the library is unavailable.
    """
    lib = load_library()
    wp = np.ascontiguousarray(waypoints, dtype=np.float64)
    bx = np.array(box, dtype=np.float64)
    V = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 2)
    off = np.ascontiguousarray(offsets, dtype=np.int32)
    n_obs = int(off.size - 1)
    max_sets = 16 * wp.shape[0] + 16
    max_verts = 16 * max_sets
    n_sets = np.zeros(1, dtype=np.int32)
    err_i = np.zeros(1, dtype=np.int32)
    err_xy = np.zeros(4, dtype=np.float64)
    for _ in range(2):
        sizes = np.zeros(max_sets, dtype=np.int32)
        out = np.zeros((max_verts, 2), dtype=np.float64)
        rc = lib.hp_inflated_sets(
            _ptr(wp, _f64p),
            int(wp.shape[0]),
            _ptr(bx, _f64p),
            _ptr(V if V.size else np.zeros((1, 2)), _f64p),
            _ptr(off, _i32p),
            n_obs,
            float(min_overlap),
            float(tol),
            float(split_gap),
            float(min_width),
            max_sets,
            max_verts,
            _ptr(sizes, _i32p),
            _ptr(out, _f64p),
            _ptr(n_sets, _i32p),
            _ptr(err_i, _i32p),
            _ptr(err_xy, _f64p),
        )
        if rc != _HP_CAPACITY:
            break
        max_sets, max_verts = int(err_i[0]) + 1, int(err_xy[0]) + 1
    ax, ay, bx_, by = (float(v) for v in err_xy)
    part = f"({ax:.3f}, {ay:.3f}) -> ({bx_:.3f}, {by:.3f})"
    if rc == _HP_ENTERS:
        raise PlanningError(f"the path segment {part} enters grown obstacle {int(err_i[0])}")
    if rc == _HP_NO_LINE:
        raise PlanningError(
            f"no separating line between a path segment and obstacle {int(err_i[0])}"
        )
    if rc == _HP_DEGENERATE:
        raise PlanningError(f"the inflated set of the path part {part} degenerated")
    if rc == _HP_OVERLAP:
        i = int(err_i[0])
        raise PlanningError(f"inflated sets {i} and {i + 1} overlap by less than {min_overlap} m^2")
    if rc != _HP_OK:
        raise PlanningError(f"native inflated sets failed (code {rc})")
    result: list[FloatArray] = []
    o = 0
    for k in sizes[: int(n_sets[0])].tolist():
        result.append(out[o : o + k])
        o += k
    return result


def search_funnel(
    corners: FloatArray,
    neighbors: NDArray[np.int32],
    start: tuple[float, float],
    goal: tuple[float, float],
    t_start: int,
    t_goal: int,
    certify: bool,
    max_goal_evaluations: int,
    heuristic_weight: float,
) -> tuple[list[int], FloatArray, float, int] | None:
    """:func:`hierplan.planning.search.search_funnel`'s search for ``t_start != t_goal``:
    (channel, waypoints, length, expanded), or None when the goal is unreachable.

    Args:
        corners: (T, 3, 2) float64 C-contiguous triangle corners (ccw).
        neighbors: (T, 3) int32 C-contiguous; the triangle across edge k (k -> k+1), or -1.

    Raises:
        PlanningError: the library is unavailable or ran out of memory.
    """
    lib = load_library()
    T = int(corners.shape[0])
    cap = 3 * T + 8
    channel = np.empty(cap, dtype=np.int32)
    path = np.empty((cap, 2), dtype=np.float64)
    n_channel = np.zeros(1, dtype=np.int32)
    n_path = np.zeros(1, dtype=np.int32)
    length = np.zeros(1, dtype=np.float64)
    expanded = ctypes.c_long(0)
    rc = lib.hp_search_funnel(
        _ptr(corners, _f64p),
        _ptr(neighbors, _i32p),
        T,
        float(start[0]),
        float(start[1]),
        float(goal[0]),
        float(goal[1]),
        int(t_start),
        int(t_goal),
        int(bool(certify)),
        int(max_goal_evaluations),
        float(heuristic_weight),
        cap,
        _ptr(channel, _i32p),
        _ptr(n_channel, _i32p),
        _ptr(path, _f64p),
        _ptr(n_path, _i32p),
        _ptr(length, _f64p),
        ctypes.byref(expanded),
    )
    if rc < 0:
        raise PlanningError(f"native funnel search failed (code {rc})")
    if rc == 0:
        return None
    wp = path[: int(n_path[0])].copy()
    return channel[: int(n_channel[0])].tolist(), wp, float(length[0]), int(expanded.value)


def grown_arrays(grown: Sequence[FloatArray]) -> tuple[FloatArray, NDArray[np.int32]]:
    """The grown obstacles as one (V, 2) vertex array and (n + 1,) offsets."""
    sizes = [int(g.shape[0]) for g in grown]
    off = np.zeros(len(sizes) + 1, dtype=np.int32)
    np.cumsum(sizes, out=off[1:])
    V = np.vstack(grown) if grown else np.zeros((0, 2))
    return np.ascontiguousarray(V, dtype=np.float64), off
