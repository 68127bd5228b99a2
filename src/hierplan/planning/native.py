"""ctypes wrapper of the native (C) kernels of the planner in ``_native/planning.c``.

Each kernel does what a numpy/shapely or pure-Python routine of the planner does, decision for
decision; on the paper's map those routines' cost was nearly all per-call overhead on arrays of
a dozen vertices (the inflated sets took ~15-20 ms):

- :func:`inflated_sets`: :func:`~hierplan.planning.feasible.feasible_sets_inflated` (same
  splits, same nearest-first cuts, same halving of thin strips, same overlap check);
- :func:`search_funnel`: :func:`~hierplan.planning.search.search_funnel`'s search and funnel;
- :func:`grow`: :func:`~hierplan.planning.cspace.grow_obstacles`'s Minkowski edge merge;
- :func:`touching_pairs`: a conservative separating-axis overlap test, for the C-space's
  no-overlay path; :func:`min_distance`: the collision pre-check;
- :func:`locate` and :func:`triangle_arrays`: :class:`~hierplan.planning.triangulation.
  Triangulation`'s point location and the arrays built from Triangle's output.

The shared library ``_native/libplanning.so`` is built by ``scripts/setup.sh`` (``cc -O2``,
ISO C99, so no floating-point contraction). :func:`available` says whether it loads (checked
once per process); callers fall back to the Python versions when it does not.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hierplan.planning.errors import PlanningError

__all__ = [
    "ABI_VERSION",
    "LIBRARY_PATH",
    "available",
    "grow",
    "grown_arrays",
    "inflated_sets",
    "load_library",
    "locate",
    "min_distance",
    "polygon_arrays",
    "search_funnel",
    "touching_pairs",
    "triangle_arrays",
]

#: The ABI version the library must report (bumped with every change of a C signature).
ABI_VERSION = 3
#: Where the shared library is looked for.
LIBRARY_PATH = Path(__file__).resolve().parent / "_native" / "libplanning.so"

FloatArray = NDArray[np.float64]

_vp = ctypes.c_void_p
_int = ctypes.c_int
_dbl = ctypes.c_double

_HP_OK, _HP_ENTERS, _HP_NO_LINE, _HP_DEGENERATE, _HP_OVERLAP = 0, 1, 2, 3, 4
_HP_CAPACITY, _HP_NOMEM = -1, -2

# Pointers go in as plain addresses (``ndarray.ctypes.data``): far cheaper per call than
# ``data_as``, which matters for kernels that themselves run in microseconds.
_SIGNATURES: dict[str, tuple[Any, list[Any]]] = {
    "hp_abi_version": (_int, []),
    # waypoints, n, box, V, off, n_obs, min_overlap, tol, split_gap, min_width, max_sets,
    # max_verts, sizes, xy, A, b, n_sets, err_i, err_xy
    "hp_inflated_sets": (
        _int,
        [_vp, _int, _vp, _vp, _vp, _int, _dbl, _dbl, _dbl, _dbl, _int, _int, *[_vp] * 7],
    ),
    # corners, nbr, T, sx, sy, gx, gy, ts, tg, certify, max_eval, weight, cap, channel,
    # n_channel, path, n_path, length, expanded
    "hp_search_funnel": (
        _int,
        [_vp, _vp, _int, _dbl, _dbl, _dbl, _dbl, _int, _int, _int, _int, _dbl, _int, *[_vp] * 6],
    ),
    "hp_grow": (_int, [_vp, _vp, _int, _vp, _int, _vp]),
    "hp_touching_pairs": (_int, [_vp, _vp, _int, _dbl, _vp, _int, _vp, _vp]),
    "hp_min_distance": (None, [_vp, _int, _vp, _vp, _int, _vp]),
    "hp_locate": (_int, [_vp, _int, _dbl, _dbl, _vp]),
    "hp_triangle_arrays": (_int, [_vp, _vp, _vp, _int, _dbl, *[_vp] * 6]),
}

_lock = threading.Lock()
_loaded: dict[Path, ctypes.CDLL | str] = {}
_ok: list[bool] = []


def load_library(path: Path | None = None) -> ctypes.CDLL:
    """The loaded kernel library (default :data:`LIBRARY_PATH`).

    Raises:
        PlanningError: the library is missing, older than ``planning.c`` beside it, does not
            load, or reports another ABI version (the message says how to build it).
    """
    p = LIBRARY_PATH if path is None else path
    hit = _loaded.get(p)
    if hit is None:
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
    try:
        for name, (res, args) in _SIGNATURES.items():
            fn = getattr(lib, name)
            fn.restype = res
            fn.argtypes = args
    except AttributeError as exc:
        return f"native planning kernels lack a function ({exc}); {build}"
    version = int(lib.hp_abi_version())
    if version != ABI_VERSION:
        return f"native planning kernels have ABI {version}, expected {ABI_VERSION}; {build}"
    return lib


def available() -> bool:
    """Whether the native kernels (at :data:`LIBRARY_PATH`) load; checked once per process."""
    if not _ok:
        try:
            load_library()
        except PlanningError:
            _ok.append(False)
        else:
            _ok.append(True)
    return _ok[0]


def _ptr(a: NDArray[Any]) -> int:
    """The data address of ``a`` (through the array interface: ``a.ctypes`` builds a helper
    object per call, several microseconds each, and a plan makes dozens of these calls)."""
    return int(a.__array_interface__["data"][0])


def inflated_sets(
    waypoints: FloatArray,
    box: tuple[float, float, float, float],
    vertices: FloatArray,
    offsets: NDArray[np.int32],
    min_overlap: float,
    tol: float,
    split_gap: float,
    min_width: float,
) -> list[tuple[FloatArray, FloatArray, FloatArray]]:
    """The inflated sets (see :func:`feasible_sets_inflated`) as (ccw vertices, A, b) with
    ``A x <= b`` one unit outward normal per edge (vertex j to j + 1).

    Args:
        waypoints: (n, 2), n >= 2, consecutive points distinct.
        box: the shrunk field (xmin, ymin, xmax, ymax).
        vertices: (V, 2) every grown obstacle's vertices, concatenated.
        offsets: (n_obs + 1,) int32: where each obstacle starts in ``vertices`` (fewer than 3
            vertices: no obstacle).

    Raises:
        PlanningError: as :func:`feasible_sets_inflated`, or the library is unavailable.
    """
    lib = load_library()
    wp = np.ascontiguousarray(waypoints, dtype=np.float64)
    bx = np.array(box, dtype=np.float64)
    V = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 2)
    if V.shape[0] == 0:
        V = np.zeros((1, 2))
    off = np.ascontiguousarray(offsets, dtype=np.int32)
    n_obs = int(off.size - 1)
    max_sets = 16 * wp.shape[0] + 16
    max_verts = 16 * max_sets
    small = np.zeros(2, dtype=np.int32)  # n_sets, err_i
    err_xy = np.zeros(4, dtype=np.float64)
    for _ in range(2):
        sizes = np.empty(max_sets, dtype=np.int32)
        xy = np.empty((max_verts, 2), dtype=np.float64)
        A = np.empty((max_verts, 2), dtype=np.float64)
        b = np.empty(max_verts, dtype=np.float64)
        rc = lib.hp_inflated_sets(
            _ptr(wp),
            int(wp.shape[0]),
            _ptr(bx),
            _ptr(V),
            _ptr(off),
            n_obs,
            float(min_overlap),
            float(tol),
            float(split_gap),
            float(min_width),
            max_sets,
            max_verts,
            _ptr(sizes),
            _ptr(xy),
            _ptr(A),
            _ptr(b),
            _ptr(small),
            small.ctypes.data + 4,
            _ptr(err_xy),
        )
        if rc != _HP_CAPACITY:
            break
        max_sets, max_verts = int(small[1]) + 1, int(err_xy[0]) + 1
    if rc != _HP_OK:
        _raise_sets_error(rc, int(small[1]), err_xy, min_overlap)
    out: list[tuple[FloatArray, FloatArray, FloatArray]] = []
    o = 0
    for k in sizes[: int(small[0])].tolist():
        out.append((xy[o : o + k], A[o : o + k], b[o : o + k]))
        o += k
    return out


def _raise_sets_error(rc: int, i: int, err_xy: FloatArray, min_overlap: float) -> None:
    ax, ay, bx, by = (float(v) for v in err_xy)
    part = f"({ax:.3f}, {ay:.3f}) -> ({bx:.3f}, {by:.3f})"
    if rc == _HP_ENTERS:
        raise PlanningError(f"the path segment {part} enters grown obstacle {i}")
    if rc == _HP_NO_LINE:
        raise PlanningError(f"no separating line between a path segment and obstacle {i}")
    if rc == _HP_DEGENERATE:
        raise PlanningError(f"the inflated set of the path part {part} degenerated")
    if rc == _HP_OVERLAP:
        raise PlanningError(f"inflated sets {i} and {i + 1} overlap by less than {min_overlap} m^2")
    raise PlanningError(f"native inflated sets failed (code {rc})")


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
    counts = np.zeros(2, dtype=np.int32)  # channel, path
    out = np.zeros(2, dtype=np.float64)  # length; expanded (a C long) in the second slot
    rc = lib.hp_search_funnel(
        _ptr(corners),
        _ptr(neighbors),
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
        _ptr(channel),
        _ptr(counts),
        _ptr(path),
        counts.ctypes.data + 4,
        _ptr(out),
        out.ctypes.data + 8,
    )
    if rc < 0:
        raise PlanningError(f"native funnel search failed (code {rc})")
    if rc == 0:
        return None
    expanded = int(out[1:].view(np.int64)[0])
    wp = path[: int(counts[1])].copy()
    return channel[: int(counts[0])].tolist(), wp, float(out[0]), expanded


def grow(
    vertices: FloatArray, offsets: NDArray[np.int32], disc: FloatArray
) -> tuple[FloatArray, NDArray[np.int32]]:
    """Minkowski sums of convex ccw polygons (concatenated ``vertices``, ``offsets``) with the
    convex ccw polygon ``disc``: (concatenated vertices, offsets), each sum having its
    polygon's vertex count plus ``len(disc)`` vertices (see
    :func:`hierplan.planning.cspace.grow_obstacles`)."""
    lib = load_library()
    V = np.ascontiguousarray(vertices, dtype=np.float64)
    off = np.ascontiguousarray(offsets, dtype=np.int32)
    D = np.ascontiguousarray(disc, dtype=np.float64)
    n = int(off.size - 1)
    nd = int(D.shape[0])
    out = np.empty((V.shape[0] + n * nd, 2), dtype=np.float64)
    if n and lib.hp_grow(_ptr(V), _ptr(off), n, _ptr(D), nd, _ptr(out)) != _HP_OK:
        raise PlanningError("native Minkowski sums ran out of memory")
    return out, (off + np.arange(n + 1, dtype=np.int32) * nd).astype(np.int32)


def touching_pairs(
    vertices: FloatArray,
    offsets: NDArray[np.int32],
    tol: float,
    box: tuple[float, float, float, float] = (-np.inf, -np.inf, np.inf, np.inf),
) -> tuple[int, NDArray[np.bool_]]:
    """How many pairs of the convex ccw polygons may meet (within ``tol`` m, conservatively:
    a pair counts unless a clear gap above ``tol`` separates it), and which polygons lie
    strictly inside ``box`` = (xmin, ymin, xmax, ymax) by more than ``tol``."""
    lib = load_library()
    V = np.ascontiguousarray(vertices, dtype=np.float64)
    if V.shape[0] == 0:
        V = np.zeros((1, 2))
    off = np.ascontiguousarray(offsets, dtype=np.int32)
    n = int(off.size - 1)
    bx = np.array(box, dtype=np.float64)
    inner = np.zeros(max(n, 1), dtype=np.uint8)
    pairs = np.empty(2, dtype=np.int32)
    count = int(
        lib.hp_touching_pairs(
            _ptr(V), _ptr(off), n, float(tol), _ptr(pairs), 0, _ptr(bx), _ptr(inner)
        )
    )
    if count < 0:
        raise PlanningError("native overlap test ran out of memory")
    return count, inner[:n].astype(bool)


def min_distance(
    points: FloatArray, vertices: FloatArray, offsets: NDArray[np.int32]
) -> FloatArray:
    """Per point (n, 2), the smallest distance (m) to the convex ccw polygons (0 inside)."""
    lib = load_library()
    P = np.ascontiguousarray(points, dtype=np.float64)
    V = np.ascontiguousarray(vertices, dtype=np.float64)
    if V.shape[0] == 0:
        V = np.zeros((1, 2))
    off = np.ascontiguousarray(offsets, dtype=np.int32)
    out = np.empty(P.shape[0], dtype=np.float64)
    lib.hp_min_distance(_ptr(P), int(P.shape[0]), _ptr(V), _ptr(off), int(off.size - 1), _ptr(out))
    return out


def locate(corners: FloatArray, x: float, y: float) -> tuple[int, float]:
    """(triangle, margin m) of :meth:`Triangulation.locate` over ``corners`` (T, 3, 2)."""
    lib = load_library()
    m = np.zeros(1, dtype=np.float64)
    t = int(lib.hp_locate(_ptr(corners), int(corners.shape[0]), float(x), float(y), _ptr(m)))
    return t, float(m[0])


def triangle_arrays(
    points: FloatArray, triangles: NDArray[np.int32], neighbors: NDArray[np.int32], min_area: float
) -> tuple[
    NDArray[np.intp], NDArray[np.intp], NDArray[np.int32], FloatArray, FloatArray, FloatArray
]:
    """Triangle's output as a triangulation's arrays: (triangles, neighbours across edge k,
    the same as int32, areas, centroids, (T, 3, 2) corners).

    Raises:
        PlanningError: a triangle is clockwise or of area at most ``min_area`` (the caller
            then takes the general path).
    """
    lib = load_library()
    pts = np.ascontiguousarray(points, dtype=np.float64)
    ti = np.ascontiguousarray(triangles, dtype=np.int32)
    ni = np.ascontiguousarray(neighbors, dtype=np.int32)
    T = int(ti.shape[0])
    tris = np.empty((T, 3), dtype=np.int64)
    nbr = np.empty((T, 3), dtype=np.int64)
    nbr32 = np.empty((T, 3), dtype=np.int32)
    areas = np.empty(T, dtype=np.float64)
    cent = np.empty((T, 2), dtype=np.float64)
    corners = np.empty((T, 3, 2), dtype=np.float64)
    bad = lib.hp_triangle_arrays(
        _ptr(pts),
        _ptr(ti),
        _ptr(ni),
        T,
        float(min_area),
        _ptr(tris),
        _ptr(nbr),
        _ptr(nbr32),
        _ptr(areas),
        _ptr(cent),
        _ptr(corners),
    )
    if bad:
        raise PlanningError(f"{bad} triangles are clockwise or degenerate")
    return tris, nbr, nbr32, areas, cent, corners


def polygon_arrays(polys: Sequence[FloatArray]) -> tuple[FloatArray, NDArray[np.int32]]:
    """Polygons as one (V, 2) vertex array and (n + 1,) int32 offsets."""
    sizes = [int(g.shape[0]) for g in polys]
    off = np.zeros(len(sizes) + 1, dtype=np.int32)
    np.cumsum(sizes, out=off[1:])
    V = np.vstack(polys) if polys else np.zeros((0, 2))
    return np.ascontiguousarray(V, dtype=np.float64), off


grown_arrays = polygon_arrays
