"""ctypes wrapper of the localiser's C kernels in ``_native/`` (one shared library).

- ``polygons.c``: for all of a frame's hulls at once what :mod:`hierplan.vision.obstacles`
  does in plain Python per hull (push the edges out, map to the floor, orient, half-planes):
  the Python path costs about 40 microseconds of interpreter overhead per obstacle on this
  machine, the kernel well under one.
- ``blobs.c``: the marker candidates of one colour (chroma signal, peaks, weighted centroids,
  moments) and the frame's noise level, as :class:`hierplan.vision.robot.RobotDetector` does
  with some ten OpenCV calls per candidate.

The Python paths stay the reference and the fallback; the tests compare the two.

The shared library is built on first use with the system C compiler (``cc -O2 -shared
-fPIC``) next to its sources, written to a temporary name and renamed into place (so that
processes starting together do not load a half-written file), and rebuilt when a source is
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
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "ABI_VERSION",
    "LIBRARY_PATH",
    "SOURCES",
    "hulls_to_polygons",
    "load",
    "marker_blobs",
    "noise_level",
]

#: The ABI version the library must report (bumped with every change of a signature).
ABI_VERSION = 3
_DIR = Path(__file__).resolve().parent / "_native"
SOURCES = (_DIR / "polygons.c", _DIR / "blobs.c")
LIBRARY_PATH = _DIR / "libhpvision.so"

_lock = threading.Lock()
_state: dict[str, ctypes.CDLL | None] = {}


def _addr(a: NDArray[Any]) -> int:
    """The data address of a contiguous array (cheaper than ``ndarray.ctypes``)."""
    return int(a.__array_interface__["data"][0])


def _build(lib: Path) -> bool:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return False
    tmp = lib.with_name(f"{lib.name}.tmp{os.getpid()}")
    try:
        done = subprocess.run(
            [cc, "-O3", "-shared", "-fPIC", "-o", str(tmp), *map(str, SOURCES), "-lm"],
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
        path = LIBRARY_PATH
        have_src = all(src.is_file() for src in SOURCES)
        stale = not path.is_file() or (
            have_src and max(src.stat().st_mtime for src in SOURCES) > path.stat().st_mtime
        )
        if stale and (not have_src or not _build(path)):
            pass  # no library, or one older than its source: the Python path
        else:
            try:
                cand = ctypes.CDLL(str(path))
                cand.hp_vision_abi.restype = ctypes.c_int
                if cand.hp_vision_abi() == ABI_VERSION:
                    fn = cand.hp_hulls_to_polygons
                    fn.restype = None
                    fn.argtypes = [
                        ctypes.c_void_p,
                        ctypes.c_void_p,
                        ctypes.c_int32,
                        ctypes.c_double,
                        *[ctypes.c_void_p] * 7,
                    ]
                    fb = cand.hp_marker_blobs
                    fb.restype = ctypes.c_int32
                    fb.argtypes = [
                        ctypes.c_void_p,
                        ctypes.c_int64,
                        *[ctypes.c_int32] * 7,
                        ctypes.c_void_p,
                        ctypes.c_double,
                        ctypes.c_double,
                        ctypes.c_void_p,
                        ctypes.c_void_p,
                    ]
                    fn2 = cand.hp_noise_level
                    fn2.restype = ctypes.c_double
                    fn2.argtypes = [ctypes.c_void_p, ctypes.c_int64, ctypes.c_int32, ctypes.c_int32]
                    lib = cand
            except (OSError, AttributeError):
                lib = None
        _state["lib"] = lib
        return lib


def hulls_to_polygons(
    lib: ctypes.CDLL,
    outlines: list[NDArray[np.float64]],
    offset_px: float,
    h: NDArray[np.float64],
) -> list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float, int]]:
    """(vertices, A, b, area, index into ``outlines``) in ``map`` of each non-degenerate
    hull in ``outlines`` (n x 2 float64 sub-pixel loops), in input order: the kernel's
    version of ``_offset_convex`` + the homography ``h`` (pixel -> world) + ``_to_polygon``."""
    counts = np.array([len(o) for o in outlines], dtype=np.int32)
    pts = np.ascontiguousarray(np.concatenate(outlines), dtype=np.float64)
    total = len(pts)
    xy = np.empty((total, 2))
    a = np.empty((total, 2))
    b = np.empty(total)
    n_out = np.empty(len(outlines), dtype=np.int32)
    area = np.empty(len(outlines))
    scratch = np.empty(4 * total)
    lib.hp_hulls_to_polygons(
        _addr(pts),
        _addr(counts),
        len(outlines),
        float(offset_px),
        _addr(h),
        _addr(xy),
        _addr(a),
        _addr(b),
        _addr(n_out),
        _addr(area),
        _addr(scratch),
    )
    out = []
    start = 0
    for k, (c, m, ar) in enumerate(
        zip(counts.tolist(), n_out.tolist(), area.tolist(), strict=True)
    ):
        if m:
            out.append((xy[start : start + m], a[start : start + m], b[start : start + m], ar, k))
        start += c
    return out


def marker_blobs(
    lib: ctypes.CDLL,
    sig: NDArray[np.uint8],
    off: tuple[int, int],
    min_chroma: int,
    floor: int,
    count: int,
    h_addr: int,
    det_h: float,
    radius_m: float,
    rows_addr: int,
    out_addr: int,
) -> int:
    """Run ``hp_marker_blobs`` on the chroma signal ``sig`` (uint8, contiguous rows; cleared
    where blobs were looked at) whose pixel (0, 0) is image pixel ``off``. The other arrays
    by address (``ndarray.ctypes.data``, taken once by the caller: per call it costs more
    than the kernel): ``h_addr`` the 3 x 3 float64 homography, ``rows_addr`` at least one
    int32 per row of ``sig``, ``out_addr`` at least ``count`` x 9 float64. Returns the number
    of blobs written."""
    ht, w = sig.shape
    return int(
        lib.hp_marker_blobs(
            _addr(sig),
            sig.strides[0],
            w,
            ht,
            off[0],
            off[1],
            min_chroma,
            floor,
            count,
            h_addr,
            det_h,
            radius_m,
            out_addr,
            rows_addr,
        )
    )


def noise_level(lib: ctypes.CDLL, image: NDArray[np.uint8]) -> float:
    """``hp_noise_level`` of the BGR ``image`` (rows contiguous, pixels 3 bytes)."""
    hh, ww = image.shape[:2]
    return float(lib.hp_noise_level(_addr(image), image.strides[0], ww, hh))
