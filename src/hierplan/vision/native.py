"""ctypes wrapper of the C obstacle-polygon kernel in ``_native/polygons.c``.

The kernel does for all of a frame's hulls at once what :mod:`hierplan.vision.obstacles` does
in plain Python per hull (push the edges out, map to the floor, orient, half-planes): the
Python path costs about 40 microseconds of interpreter overhead per obstacle on this machine,
the kernel well under one. The Python path stays the reference and the fallback; the tests
compare the two.

The shared library is built on first use with the system C compiler (``cc -O2 -shared
-fPIC``) next to its source, written to a temporary name and renamed into place (so that
processes starting together do not load a half-written file), and rebuilt when the source is
newer. No compiler, a failed build or a library that does not load: :func:`load` returns
``None`` and the detector uses Python.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import threading
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["ABI_VERSION", "LIBRARY_PATH", "SOURCE_PATH", "hulls_to_polygons", "load"]

#: The ABI version the kernel must report.
ABI_VERSION = 1
SOURCE_PATH = Path(__file__).resolve().parent / "_native" / "polygons.c"
LIBRARY_PATH = SOURCE_PATH.with_name("libhpvision.so")

_lock = threading.Lock()
_state: dict[str, ctypes.CDLL | None] = {}

_i32p = ctypes.POINTER(ctypes.c_int32)
_f64p = ctypes.POINTER(ctypes.c_double)


def _build(src: Path, lib: Path) -> bool:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return False
    tmp = lib.with_name(f"{lib.name}.tmp{os.getpid()}")
    try:
        done = subprocess.run(
            [cc, "-O2", "-shared", "-fPIC", "-o", str(tmp), str(src), "-lm"],
            capture_output=True,
            timeout=60,
            check=False,
        )
        if done.returncode != 0:
            return False
        os.replace(tmp, lib)
        return True
    except (OSError, subprocess.SubprocessError):
        return False
    finally:
        tmp.unlink(missing_ok=True)


def load() -> ctypes.CDLL | None:
    """The loaded kernel, building it first if needed; ``None`` if it cannot be had."""
    with _lock:
        if "lib" in _state:
            return _state["lib"]
        lib: ctypes.CDLL | None = None
        src, path = SOURCE_PATH, LIBRARY_PATH
        stale = not path.is_file() or (src.is_file() and src.stat().st_mtime > path.stat().st_mtime)
        if stale and (not src.is_file() or not _build(src, path)):
            pass  # no library, or one older than its source: the Python path
        else:
            try:
                cand = ctypes.CDLL(str(path))
                cand.hp_vision_abi.restype = ctypes.c_int
                if cand.hp_vision_abi() == ABI_VERSION:
                    fn = cand.hp_hulls_to_polygons
                    fn.restype = None
                    fn.argtypes = [
                        _i32p,
                        _i32p,
                        ctypes.c_int32,
                        ctypes.c_double,
                        _f64p,
                        _f64p,
                        _f64p,
                        _f64p,
                        _i32p,
                        _f64p,
                        _f64p,
                    ]
                    lib = cand
            except (OSError, AttributeError):
                lib = None
        _state["lib"] = lib
        return lib


def hulls_to_polygons(
    lib: ctypes.CDLL,
    outlines: list[NDArray[np.int32]],
    offset_px: float,
    h: NDArray[np.float64],
) -> list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]]:
    """(vertices, A, b, area) in ``map`` of each non-degenerate hull in ``outlines`` (n x 2
    int32 pixel loops), in input order: the kernel's version of ``_offset_convex`` + the
    homography ``h`` (pixel -> world) + ``_to_polygon``."""
    counts = np.array([len(o) for o in outlines], dtype=np.int32)
    pts = np.ascontiguousarray(np.concatenate(outlines), dtype=np.int32)
    total = len(pts)
    xy = np.empty((total, 2))
    a = np.empty((total, 2))
    b = np.empty(total)
    n_out = np.empty(len(outlines), dtype=np.int32)
    area = np.empty(len(outlines))
    scratch = np.empty(4 * total)
    lib.hp_hulls_to_polygons(
        pts.ctypes.data_as(_i32p),
        counts.ctypes.data_as(_i32p),
        len(outlines),
        float(offset_px),
        h.ctypes.data_as(_f64p),
        xy.ctypes.data_as(_f64p),
        a.ctypes.data_as(_f64p),
        b.ctypes.data_as(_f64p),
        n_out.ctypes.data_as(_i32p),
        area.ctypes.data_as(_f64p),
        scratch.ctypes.data_as(_f64p),
    )
    out = []
    start = 0
    for c, m, ar in zip(counts.tolist(), n_out.tolist(), area.tolist(), strict=True):
        if m:
            out.append((xy[start : start + m], a[start : start + m], b[start : start + m], ar))
        start += c
    return out
