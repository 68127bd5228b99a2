"""Polygon outlines of dark regions from sub-pixel edge points, and their convex pieces.

Pure geometry in pixel coordinates (x right, y down), no image access:

- :func:`refine_loop`: a region's coarse boundary loop (pixel centres, simplified) and the
  sub-pixel points where the brightness crosses the edge's mid level become a polygon whose
  edges are lines fitted to those points, each pushed outward by its own uncertainty. Points
  near a corner are not used (blur bends the mid-level contour there); a chain of short,
  unresolved edges between two fitted ones (a blurred tip or corner) is replaced by the two
  fitted lines' intersection: a wedge's tip is where its edges meet, not where its pixels end.
- :func:`convex_pieces`: a simple polygon split into convex pieces whose union is the polygon
  (ear-clipping triangulation, then Hertel-Mehlhorn merging: at most four times the fewest
  pieces possible).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr

__all__ = ["blur_from_step", "convex_pieces", "refine_loop", "signed_area"]

FloatArray = NDArray[np.float64]


def _step_table() -> tuple[FloatArray, FloatArray]:
    sig = np.linspace(0.25, 3.0, 112)
    t = (np.arange(64) + 0.5) / 64
    # The mean, over where the edge lies between the two pixel centres, of the step of a
    # Gaussian-blurred edge (unit contrast) across them.
    step = np.array([float(np.mean(ndtr((1 - t) / s) - ndtr(-t / s))) for s in sig])
    return step[::-1], sig[::-1]


_STEP, _SIGMA = _step_table()


def blur_from_step(ratio: float) -> float:
    """The Gaussian blur sigma (px) of an edge whose brightness changes, between two pixel
    centres straddling it head-on, by ``ratio`` of its contrast on average (clipped to the
    table's 0.25-3 px)."""
    return float(np.interp(ratio, _STEP, _SIGMA))


def signed_area(poly: FloatArray) -> float:
    """Shoelace signed area of the loop ``poly`` (n x 2), positive for the orientation whose
    outward edge normal is (e_y, -e_x)."""
    x, y = poly[:, 0], poly[:, 1]
    inner = float(x[:-1] @ y[1:] - x[1:] @ y[:-1])
    return 0.5 * (inner + float(x[-1] * y[0] - x[0] * y[-1]))


def _simplify(loop: FloatArray, eps: float) -> list[int]:
    """Douglas-Peucker (``cv2.approxPolyDP``) on the closed ordered ``loop``: the indices
    (increasing) of the kept points; no point lies farther than ``eps`` from the chord of its
    span."""
    f32 = np.ascontiguousarray(loop, dtype=np.float32)
    kept = cv2.approxPolyDP(f32.reshape(-1, 1, 2), eps, True).reshape(-1, 2)
    where = {(float(x), float(y)): i for i, (x, y) in enumerate(f32.tolist())}
    return sorted({where[(float(x), float(y))] for x, y in kept.tolist()})


def _line(
    q: FloatArray, hint: FloatArray, ends: FloatArray, sigma_floor: float, min_points: int
) -> tuple[FloatArray, float, float] | None:
    """The least-squares line through ``q`` (unit normal on the side of ``hint``, offset)
    and its offset's prediction error at ``ends`` (the larger), or ``None``: fewer than
    ``min_points`` points, spread along the line by less than 1 px, or a line more than 30
    degrees off ``hint``'s edge."""
    cnt = len(q)
    if cnt < min_points:
        return None
    mean = q.mean(axis=0)
    d = q - mean
    sxx, syy, sxy = float(d[:, 0] @ d[:, 0]), float(d[:, 1] @ d[:, 1]), float(d[:, 0] @ d[:, 1])
    major = 0.5 * math.atan2(2.0 * sxy, sxx - syy)  # the direction of most spread
    nv = np.array([-math.sin(major), math.cos(major)])
    if float(nv @ hint) < 0:
        nv = -nv
    if float(nv @ hint) < math.cos(math.radians(30)):
        return None
    t_dir = np.array([-nv[1], nv[0]])
    t = d @ t_dir
    stt = float(t @ t)
    if float(t.max() - t.min()) < 1.0:
        return None
    res = d @ nv
    sig = max(math.sqrt(float(res @ res) / max(cnt - 2, 1)), sigma_floor)
    te = (ends - mean) @ t_dir
    se = sig * np.sqrt(1.0 / cnt + te**2 / stt)
    return nv, float(nv @ mean), float(se.max())


def _meet(n0: FloatArray, c0: float, n1: FloatArray, c1: float) -> FloatArray | None:
    det = n0[0] * n1[1] - n0[1] * n1[0]
    if abs(det) < 0.17:  # closer to parallel than about 10 degrees
        return None
    return np.array([(c0 * n1[1] - n0[1] * c1) / det, (n0[0] * c1 - c0 * n1[0]) / det])


class _Span:
    """A straight stretch of the loop: its points, end vertices and, once fitted, the line
    (unit outward normal ``n``, offset ``c`` with growth) it stands for."""

    __slots__ = ("a", "b", "c", "fitted", "n", "pts", "used")

    def __init__(self, pts: FloatArray, a: FloatArray, b: FloatArray) -> None:
        self.pts, self.a, self.b = pts, a, b
        e = b - a
        ln = max(math.hypot(e[0], e[1]), 1e-12)
        self.n = np.array([e[1] / ln, -e[0] / ln])
        self.fitted = False
        self.used = -1
        # Unfitted: the chord, out past its farthest point.
        self.c = float(self.n @ a) + max(float((pts @ self.n).max() - self.n @ a), 0.0)

    @property
    def length(self) -> float:
        return float(math.hypot(*(self.b - self.a)))


def refine_loop(
    loop: FloatArray,
    blur_px: float = 1.0,
    grow_px: float = 0.1,
    eps_px: float = 0.35,
    chord_push: float = 0.6,
    sigma_floor: float = 0.05,
    k_sigma: float = 3.0,
    min_points: int = 4,
    min_span_px: float = 3.0,
    merge_deg: float = 10.0,
    zone_sigmas: float = 1.5,
) -> FloatArray | None:
    """A polygon (n x 2 px, positive signed area) from the ordered mid-level edge points
    ``loop`` (m x 2, a closed sub-pixel contour of one region), or ``None`` (too few).

    The loop is split into straight spans (Douglas-Peucker, ``eps_px``). A span at least
    ``min_span_px`` long with at least ``min_points`` points outside its corner zones
    (within two ``blur_px`` sigmas of the neighbouring edge, where blur bends the contour)
    becomes the least-squares line through them, pushed outward by ``grow_px`` plus
    ``k_sigma`` times the line's prediction error at the span's ends (residual sigma at
    least ``sigma_floor``). Neighbouring fitted spans less than ``merge_deg`` apart, and an
    unfitted span whose points lie on a neighbour's line, are one edge. A span without a fit
    keeps its chord, pushed out past its farthest point by ``chord_push``. A run of unfitted
    spans between two fitted ones (a blurred tip or corner) becomes the two lines'
    intersection (see :func:`_tip`)."""
    if len(loop) < 6:
        return None
    if signed_area(loop) < 0:
        loop = loop[::-1].copy()
    m = len(loop)
    vid = _simplify(loop, eps_px)
    if len(vid) < 3:
        return None
    spans: list[_Span] = []
    for i, v0 in enumerate(vid):
        v1 = vid[(i + 1) % len(vid)]
        idx = np.arange(v0, v1 + 1) if v1 > v0 else np.r_[np.arange(v0, m), np.arange(0, v1 + 1)]
        spans.append(_Span(loop[idx], loop[v0], loop[v1]))
    for sp in spans:
        sp.c += chord_push

    def fit(sp: _Span, keep: NDArray[np.bool_] | None) -> bool:
        if sp.length < min_span_px:
            return False
        q = sp.pts if keep is None else sp.pts[keep]
        line = _line(q, sp.n, np.array([sp.a, sp.b]), sigma_floor, min_points)
        if line is None:
            return False
        sp.n, off, se = line
        sp.c = off + grow_px + k_sigma * se
        sp.fitted = True
        sp.used = len(q)
        return True

    def zones(i: int) -> NDArray[np.bool_]:
        """Points of span i clear of the corners its line forms with the neighbouring
        spans' lines."""
        sp = spans[i]
        keep = np.ones(len(sp.pts), dtype=bool)
        along_dir = np.array([-sp.n[1], sp.n[0]])  # start -> end
        k = len(spans)
        for other, at_end in ((spans[(i + 1) % k], True), (spans[i - 1], False)):
            x = _meet(sp.n, sp.c, other.n, other.c)
            if x is None:
                continue
            ang = _angle(sp.n, other.n) if at_end else _angle(other.n, sp.n)
            if ang >= math.pi:
                continue  # reflex: blur swells the region there, conservatively
            if ang < math.pi / 2:
                z = zone_sigmas * blur_px / math.sin(ang)
            else:
                z = zone_sigmas * blur_px * math.sin(math.pi - ang)
            along = (x - sp.pts) @ along_dir if at_end else (sp.pts - x) @ along_dir
            keep &= along >= z
        return keep

    for sp in spans:
        fit(sp, None)

    def merge() -> bool:
        k = len(spans)
        for i in range(k):
            s0, s1 = spans[i], spans[(i + 1) % k]
            same = False
            inner: NDArray[np.bool_] | None = None
            if s0.fitted and s1.fitted:
                cos = float(s0.n @ s1.n)
                same = cos >= math.cos(math.radians(merge_deg))
                if not same and cos >= math.cos(math.radians(2.5 * merge_deg)):
                    # A short span bent off its neighbour by blur near a tip: the same edge
                    # (the points near the tip are left out of its fit below).
                    same = min(s0.length, s1.length) < 2.0 * min_span_px
            elif s0.fitted != s1.fitted:
                f, u = (s0, s1) if s0.fitted else (s1, s0)
                res = u.pts @ f.n - (f.c - grow_px)
                same = bool(np.all(np.abs(res) <= 2.0 * eps_px))
            if not same:
                continue
            joined = _Span(np.concatenate([s0.pts, s1.pts[1:]]), s0.a, s1.b)
            joined.c += chord_push
            if not fit(joined, inner):
                continue
            spans[i] = joined
            del spans[(i + 1) % k]
            return True
        return False

    while len(spans) > 3 and merge():
        pass
    # With the lines known, each is fitted again without the points near its corners (a
    # span wholly that near is no longer fitted), until nothing changes.
    for _ in range(4):
        changed = False
        for i in range(len(spans)):
            sp = spans[i]
            if not sp.fitted:
                continue
            keep = zones(i)
            if int(keep.sum()) == sp.used:
                continue
            changed = True
            saved = (sp.n, sp.c)
            sp.fitted = False
            if not fit(sp, keep):
                e = sp.b - sp.a
                ln = max(math.hypot(e[0], e[1]), 1e-12)
                sp.n = np.array([e[1] / ln, -e[0] / ln])
                sp.c = _Span(sp.pts, sp.a, sp.b).c + chord_push
                del saved
        if not changed:
            break
    k = len(spans)
    alive = [True] * k
    tips: dict[int, list[FloatArray]] = {}  # fitted span i -> the vertices after it
    fitted = [sp.fitted for sp in spans]
    if any(fitted) and not all(fitted):
        first = fitted.index(True)
        i = first
        while True:
            j = (i + 1) % k
            run = []
            while not fitted[j]:
                run.append(j)
                j = (j + 1) % k
            if run:
                pts = np.concatenate([spans[r].pts for r in run])
                si, sj = spans[i], spans[j]
                corner = _tip(si.n, si.c, sj.n, sj.c, pts, blur_px, grow_px)
                if corner is not None:
                    for r in run:
                        alive[r] = False
                    tips[i] = corner
            i = j
            if i == first:
                break
    idx = [i for i in range(k) if alive[i]]
    if len(idx) < 3:
        return None
    out: list[FloatArray] = []
    for t_, i in enumerate(idx):
        j = idx[(t_ + 1) % len(idx)]
        if i in tips:
            out += tips[i]
            continue
        si, sj = spans[i], spans[j]
        x = _meet(si.n, si.c, sj.n, sj.c)
        if x is None:
            # Nearly parallel neighbours: their shared vertex, pushed out onto both lines.
            p = si.b
            avg = si.n + sj.n
            avg /= max(float(np.hypot(*avg)), 1e-9)
            push = max(si.c - float(si.n @ p), sj.c - float(sj.n @ p), 0.0)
            x = p + avg * push / max(float(avg @ si.n), 0.5)
        out.append(x)
    return np.array(out)


def _angle(n0: FloatArray, n1: FloatArray) -> float:
    """The interior angle (rad) of the corner of lines with outward normals n0 then n1."""
    turn = math.atan2(n0[0] * n1[1] - n0[1] * n1[0], float(n0 @ n1))
    return math.pi - turn


#: How far inside a wedge's apex, in blur sigmas over sin(half the angle), its blurred
#: brightness crosses the mid level: 0.674 = -Phi^-1(1/4), for the two edges taken as
#: independent (which overstates the distance near the apex, so it errs outward).
_TIP_SIGMAS = 0.674
#: How far inside a right-angled corner (blur sigmas, along its bisector) the mid-level
#: contour passes: 0.8 measured on a blurred corner, rounded up.
_BLUNT_SIGMAS = 1.0
#: Fitted lines closer to parallel than this (rad) are taken for a bar's two sides, not a tip.
_SHARPEST = math.radians(10.0)
#: The sharpest tip allowed for (rad): a run's recess is never taken larger than this
#: wedge's (fitted lines of a bar's end can meet at any small angle).
_SHARPEST_TIP = math.radians(20.0)


def _tip(
    n0: FloatArray,
    c0: float,
    n1: FloatArray,
    c1: float,
    pts: FloatArray,
    blur_px: float,
    grow_px: float,
) -> list[FloatArray] | None:
    """The vertices replacing a run of unfitted spans (its mid-level points ``pts``)
    between the fitted lines (n0, c0) and (n1, c1), or ``None`` to keep the run.

    At a convex corner the lines' intersection, cut (by a line across the bisector) where an
    obstacle whose mid-level contour ends at the run's farthest point can reach at most: a
    wedge's contour ends ``_TIP_SIGMAS`` blur sigmas / sin(angle / 2) inside its apex, and
    anything blunter inside the lines ends farther out. At a reflex corner the
    intersection. ``None`` when the lines are nearly parallel or a point lies outside."""
    x = _meet(n0, c0, n1, c1)
    if x is None:
        return None
    out0 = float((pts @ n0).max()) - c0
    out1 = float((pts @ n1).max()) - c1
    convex = (n0[0] * n1[1] - n0[1] * n1[0]) > 0
    if convex:
        # Lines a little off near the corner: pushed out there to hold the run's points.
        if max(out0, out1) > 1.0:
            return None
        c0, c1 = c0 + max(out0, 0.0), c1 + max(out1, 0.0)
        x = _meet(n0, c0, n1, c1)
        if x is None:
            return None
    elif not bool(np.all(np.minimum(pts @ n0 - c0, pts @ n1 - c1) <= 0.25)):
        return None
    half = 0.5 * min(_angle(n0, n1), math.pi)
    if convex and 2.0 * half < _SHARPEST:
        return None  # two edges of a thin bar, not a tip: keep its end
    recess = _TIP_SIGMAS * blur_px / math.sin(max(half, 0.5 * _SHARPEST_TIP))
    zone = 2.0 * blur_px / max(math.sin(min(2 * half, math.pi / 2)), 0.05)
    if float(np.hypot(*(pts - x).T).max()) > zone + recess + 1.0:
        return None  # not a corner's rounding: a feature of its own
    if not convex:
        return [x]
    b = n0 + n1
    b /= max(float(np.hypot(*b)), 1e-12)
    far = float((pts @ b).max())
    # A wedge's mid-level contour ends where the wedge is about 1.35 sigmas wide; wider
    # there, the end is blunt (a bar's end): its contour ends on it, but for its corners.
    width = 2.0 * (float(x @ b) - far) * math.tan(half)
    if width > 2.0 * _TIP_SIGMAS * blur_px / math.cos(half) + blur_px:
        recess = _BLUNT_SIGMAS * blur_px
    reach = far + recess + grow_px
    if float(x @ b) <= reach:
        return [x]
    p = _meet(n0, c0, b, reach)
    q = _meet(b, reach, n1, c1)
    if p is None or q is None:
        return [x]
    return [p, q]


def _cross(o: FloatArray, a: FloatArray, b: FloatArray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _triangulate(poly: FloatArray) -> list[tuple[int, int, int]]:
    """Ear clipping of a simple polygon of positive signed area (indices into ``poly``)."""
    idx = list(range(len(poly)))
    tris: list[tuple[int, int, int]] = []
    guard = 0
    while len(idx) > 3 and guard < 10 * len(poly) ** 2:
        guard += 1
        m = len(idx)
        for t in range(m):
            i0, i1, i2 = idx[t - 1], idx[t], idx[(t + 1) % m]
            a, b, c = poly[i0], poly[i1], poly[i2]
            if _cross(a, b, c) <= 1e-12:
                continue  # reflex or flat: not an ear
            ear = True
            for j in idx:
                if j in (i0, i1, i2):
                    continue
                p = poly[j]
                if _cross(a, b, p) >= 0 and _cross(b, c, p) >= 0 and _cross(c, a, p) >= 0:
                    ear = False
                    break
            if ear:
                tris.append((i0, i1, i2))
                del idx[t]
                break
        else:
            # No ear (rounding on a nearly flat polygon): drop the flattest vertex.
            t = min(
                range(m),
                key=lambda q: abs(_cross(poly[idx[q - 1]], poly[idx[q]], poly[idx[(q + 1) % m]])),
            )
            del idx[t]
    if len(idx) == 3:
        tris.append((idx[0], idx[1], idx[2]))
    return tris


def _convex_at(poly: FloatArray, loop: list[int], tol: float) -> bool:
    m = len(loop)
    for t in range(m):
        if _cross(poly[loop[t - 1]], poly[loop[t]], poly[loop[(t + 1) % m]]) < -tol:
            return False
    return True


def convex_pieces(poly: FloatArray, tol: float = 1e-9) -> list[FloatArray]:
    """Convex pieces (each n x 2, positive signed area) of the simple polygon ``poly``
    (either orientation) whose union is ``poly``."""
    if signed_area(poly) < 0:
        poly = poly[::-1].copy()
    if _convex_at(poly, list(range(len(poly))), tol):
        return [poly]
    pieces = [list(t) for t in _triangulate(poly)]
    merged = True
    while merged:
        merged = False
        for a in range(len(pieces)):
            pa = pieces[a]
            for b in range(a + 1, len(pieces)):
                pb = pieces[b]
                joined = _join(pa, pb)
                if joined is not None and _convex_at(poly, joined, tol):
                    pieces[a] = joined
                    del pieces[b]
                    merged = True
                    break
            if merged:
                break
    return [poly[p] for p in pieces]


def _join(pa: list[int], pb: list[int]) -> list[int] | None:
    """The loop of two counter-clockwise index loops that share one edge (a diagonal), or
    ``None``."""
    na, nb = len(pa), len(pb)
    pos_b = {v: t for t, v in enumerate(pb)}
    for t in range(na):
        u, v = pa[t], pa[(t + 1) % na]
        # The shared edge runs u -> v in pa and v -> u in pb.
        if v in pos_b and pb[(pos_b[v] + 1) % nb] == u:
            s = pos_b[u]
            rest = [pb[(s + q) % nb] for q in range(1, nb - 1)]
            return pa[: t + 1] + rest + pa[t + 1 :]
    return None
