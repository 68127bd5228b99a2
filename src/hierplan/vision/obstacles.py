"""Obstacle detection (near-black regions -> convex polygons in ``map``) and id tracking.

A pixel is dark when its brightness (max of B, G, R) is below ``dark_ratio`` times the local
floor brightness, estimated as a dilated (max-filtered) low-resolution copy of the image: the
test is therefore independent of uneven lighting. The default ratio 0.5 is a little below the
midpoint between the floor and a near-black obstacle (about 0.56) because the max filter picks
the floor's noise peaks, biasing the floor estimate up; with it the mask edge sits on the true
edge under blur (tuned on rendered frames, see bench/bench_vision.py).
The robot's grey top and its coloured discs are much brighter than that and never count.
Each outer contour larger than ``min_area`` becomes its convex hull, simplified with
Douglas-Peucker, pushed out by ``edge_offset_px`` (0.3 px: the contour runs through boundary
pixel *centres*, up to half a pixel inside the edge; the hull touches the outermost ones) and
mapped to the floor through the calibration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from hierplan.geometry import ConvexPolygon
from hierplan.vision import native as _native
from hierplan.vision.calibration import Calibration
from hierplan.vision.errors import VisionError

__all__ = ["ObstacleDetector", "ObstacleTracker", "TrackedObstacle", "polygons_differ"]

FloatArray = NDArray[np.float64]
ImageU8 = NDArray[np.uint8]
#: ``cv2.split`` of a BGR image.
Channels = Sequence[Any]


def _offset_convex(pts: Sequence[Sequence[float]], d: float) -> list[tuple[float, float]]:
    """Move every edge of the convex polygon ``pts`` (either orientation, no repeated
    vertices) outward by ``d`` (mitred corners). Plain floats: a polygon has only a handful of
    vertices, for which numpy's per-call cost dominates (measured: a vectorised version over
    all of a frame's polygons at once is slower)."""
    n = len(pts)
    area2 = 0.0
    for i in range(n):
        x0, y0 = pts[i]
        x1, y1 = pts[(i + 1) % n]
        area2 += x0 * y1 - x1 * y0
    # (e_y, -e_x) points outward for loops of positive signed area (in raw coordinates).
    sign = 1.0 if area2 > 0 else -1.0
    normals: list[tuple[float, float]] = []
    for i in range(n):
        x0, y0 = pts[i]
        x1, y1 = pts[(i + 1) % n]
        ex, ey = x1 - x0, y1 - y0
        ln = math.hypot(ex, ey) or 1.0
        normals.append((sign * ey / ln, -sign * ex / ln))
    out: list[tuple[float, float]] = []
    px, py = normals[-1]  # the edge ending at vertex 0
    for i in range(n):
        cx, cy = normals[i]
        k = d / max(1.0 + px * cx + py * cy, 0.3)  # cap the mitre of very sharp corners
        out.append((pts[i][0] + k * (px + cx), pts[i][1] + k * (py + cy)))
        px, py = cx, cy
    return out


def _to_polygon(world: list[tuple[float, float]]) -> tuple[ConvexPolygon, float] | None:
    """A counter-clockwise :class:`ConvexPolygon` with its half-planes from the convex loop
    ``world`` (either orientation) and its area, or ``None`` if degenerate."""
    n = len(world)
    area2 = 0.0
    for i in range(n):
        x0, y0 = world[i]
        x1, y1 = world[(i + 1) % n]
        area2 += x0 * y1 - x1 * y0
    if abs(area2) <= 2e-6:
        return None  # a sliver: not an obstacle
    if area2 < 0:
        world = world[::-1]
    verts: list[float] = []
    rows: list[float] = []
    offs: list[float] = []
    for i in range(n):
        x0, y0 = world[i]
        x1, y1 = world[(i + 1) % n]
        ex, ey = x1 - x0, y1 - y0
        ln = math.hypot(ex, ey)
        if ln <= 1e-9:
            continue  # a repeated vertex
        ax, ay = ey / ln, -ex / ln
        verts += (x0, y0)
        rows += (ax, ay)
        offs.append(ax * x0 + ay * y0)
    m = len(offs)
    if m < 3:
        return None
    # The three arrays are contiguous pieces of one buffer: one conversion from Python
    # floats instead of three (which cost more than the rest of this function).
    buf = np.array(verts + rows + offs)
    poly = ConvexPolygon(
        vertices=buf[: 2 * m].reshape(m, 2), A=buf[2 * m : 4 * m].reshape(m, 2), b=buf[4 * m :]
    )
    return poly, abs(area2) / 2.0


class ObstacleDetector:
    """Finds near-black convex obstacles in BGR frames taken through ``calibration``.

    ``dark_ratio``: brightness ratio to the local floor below which a pixel is an obstacle;
    ``min_area``: smallest obstacle kept (m^2); ``simplify_px``: Douglas-Peucker tolerance (px);
    ``edge_offset_px``: outward correction of the hull (px); ``floor_cell``: downsampling factor
    of the floor estimate (px); obstacles up to about ``7 * floor_cell`` pixels across are
    measured against the true floor.

    ``reuse``: in a stream, :meth:`detect` returns the previous outlines again when the dark
    mask has not changed since the frame they were measured on: no 2 x 2-pixel block of the
    mask flipped (pixel noise only flips isolated pixels along the edges; anything
    that covers, uncovers, adds or moves an obstacle by two pixels or more flips whole
    blocks). The mask itself is computed from every frame. ``reused`` and ``measured`` count
    the two outcomes.

    ``native``: map the hulls to polygons with the C kernel of :mod:`hierplan.vision.native`
    (``None``: when it can be built and loaded; ``True``: required; ``False``: plain Python,
    the reference). Both give the same polygons (to rounding).

    Raises:
        VisionError: a parameter out of range.
    """

    def __init__(
        self,
        calibration: Calibration,
        dark_ratio: float = 0.5,
        min_area: float = 0.002,
        simplify_px: float = 0.6,
        edge_offset_px: float = 0.3,
        floor_cell: int = 8,
        reuse: bool = False,
        native: bool | None = None,
    ) -> None:
        if not 0 < dark_ratio < 1:
            raise VisionError(f"dark_ratio must be in (0, 1), got {dark_ratio}")
        if not (min_area >= 0 and simplify_px >= 0 and math.isfinite(edge_offset_px)):
            raise VisionError("min_area and simplify_px must be >= 0, edge_offset_px finite")
        if not 2 <= floor_cell <= 32:
            raise VisionError(f"floor_cell must be in [2, 32], got {floor_cell}")
        self.calibration = calibration
        self.dark_ratio = float(dark_ratio)
        self.simplify_px = float(simplify_px)
        self.edge_offset_px = float(edge_offset_px)
        self.floor_cell = int(floor_cell)
        self.reuse = bool(reuse)
        self.reused = 0
        self.measured = 0
        w, h = calibration.image_size
        centre = calibration.pixel_to_world([[(w - 1) / 2.0, (h - 1) / 2.0]])[0]
        ppm = calibration.pixels_per_metre(centre)
        self.min_area_px = float(min_area) * ppm * ppm
        self._small = (max(w // self.floor_cell, 1), max(h // self.floor_cell, 1))
        self._half = (max(w // 2, 1), max(h // 2, 1))
        self._kernel = np.ones((7, 7), np.uint8)
        self._hinv = [[float(c) for c in row] for row in calibration.H_inv]
        self._h = np.ascontiguousarray(calibration.H_inv, dtype=np.float64)
        self._lib = None if native is False else _native.load()
        if native and self._lib is None:
            raise VisionError(
                f"the native obstacle kernel {_native.LIBRARY_PATH.name} cannot be built or "
                "loaded (no C compiler?); use native=None or False"
            )
        self._roi: ImageU8 | None = None
        if calibration.field is not None:
            fw, fh = calibration.field
            corners = calibration.world_to_pixel(np.array([[0, 0], [fw, 0], [fw, fh], [0, fh]]))
            roi = np.zeros((h, w), np.uint8)
            cv2.fillPoly(roi, [np.round(corners * 16).astype(np.int32)], 255, cv2.LINE_8, 4)
            self._roi = roi
        # Scratch images, reused from frame to frame (never handed out).
        self._v = np.empty((h, w), np.uint8)
        self._thr = np.empty((h, w), np.uint8)
        self._diff = np.empty((h, w), np.uint8)
        self._pairs = np.empty((h - 1, w), np.uint8)
        self._blocks = np.empty((h - 1, w - 1), np.uint8)
        self._ref_mask: ImageU8 | None = None
        self._ref_polygons: list[ConvexPolygon] = []

    def mask(self, image: ImageU8, channels: Channels | None = None) -> ImageU8:
        """The obstacle mask (uint8, 255 = obstacle) of a BGR frame (a new array)."""
        b, g, r = channels if channels is not None else cv2.split(image)
        v = cv2.max(b, g, dst=self._v)
        v = cv2.max(v, r, dst=self._v)
        # Area averaging by halves first: the same cell means (up to rounding), but OpenCV's
        # 2x area path is several times faster than a direct 8x one.
        half = cv2.resize(v, self._half, interpolation=cv2.INTER_AREA)
        small = cv2.resize(half, self._small, interpolation=cv2.INTER_AREA)
        floor = cv2.dilate(small, self._kernel)
        w, h = self.calibration.image_size
        thr = cv2.resize(
            cv2.convertScaleAbs(floor, alpha=self.dark_ratio),
            (w, h),
            dst=self._thr,
            interpolation=cv2.INTER_LINEAR,
        )
        m = cv2.compare(v, thr, cv2.CMP_LT)
        if self._roi is not None:
            m = cv2.bitwise_and(m, self._roi, dst=m)
        return np.asarray(m, dtype=np.uint8)

    def _unchanged(self, mask: ImageU8) -> bool:
        """Whether no 2 x 2 block of ``mask`` differs from the reference mask."""
        ref = self._ref_mask
        if ref is None:
            return False
        d = cv2.bitwise_xor(mask, ref, dst=self._diff)
        pairs = cv2.bitwise_and(d[:-1, :], d[1:, :], dst=self._pairs)  # a pixel and the one below
        blocks = cv2.bitwise_and(pairs[:, :-1], pairs[:, 1:], dst=self._blocks)  # ... and right
        return not cv2.hasNonZero(blocks)

    def _outlines(self, mask: ImageU8) -> list[NDArray[np.int32]]:
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        out: list[NDArray[np.int32]] = []
        for c in contours:
            if len(c) < 3 or cv2.contourArea(c) < self.min_area_px:
                continue
            hull = cv2.convexHull(c)
            if self.simplify_px > 0:
                # Douglas-Peucker keeps a subset of the hull's vertices in order: still convex.
                hull = cv2.approxPolyDP(hull, self.simplify_px, True)
            if len(hull) >= 3:
                out.append(np.asarray(hull, dtype=np.int32).reshape(-1, 2))
        return out

    def detect_pixels(self, image: ImageU8, channels: Channels | None = None) -> list[FloatArray]:
        """Obstacle outlines in pixels (convex, simplified, edge-corrected), one n x 2 per blob."""
        return [
            np.array(_offset_convex(o.tolist(), self.edge_offset_px))
            for o in self._outlines(self.mask(image, channels))
        ]

    def detect(self, image: ImageU8, channels: Channels | None = None) -> list[ConvexPolygon]:
        """Obstacles in ``image`` as convex polygons in ``map`` (m), largest first.
        ``channels``: ``cv2.split(image)`` if the caller already has it."""
        mask = self.mask(image, channels)
        if self.reuse and self._unchanged(mask):
            self.reused += 1
            return list(self._ref_polygons)
        self.measured += 1
        outlines = self._outlines(mask)
        if self._lib is not None and outlines:
            found = [
                ConvexPolygon(vertices=v, A=a, b=b)
                for v, a, b, _ in sorted(
                    _native.hulls_to_polygons(self._lib, outlines, self.edge_offset_px, self._h),
                    key=lambda r: -r[3],
                )
            ]
            if self.reuse:
                self._ref_mask, self._ref_polygons = mask, found
            return list(found)
        h = self._hinv
        polys: list[tuple[ConvexPolygon, float]] = []
        for outline in outlines:
            world: list[tuple[float, float]] = []
            for u, v in _offset_convex(outline.tolist(), self.edge_offset_px):
                # The homography preserves convexity on the field's side of the horizon.
                q = h[2][0] * u + h[2][1] * v + h[2][2]
                world.append(
                    (
                        (h[0][0] * u + h[0][1] * v + h[0][2]) / q,
                        (h[1][0] * u + h[1][1] * v + h[1][2]) / q,
                    )
                )
            poly = _to_polygon(world)
            if poly is not None:
                polys.append(poly)
        polys.sort(key=lambda pa: -pa[1])
        found = [p for p, _ in polys]
        if self.reuse:
            self._ref_mask, self._ref_polygons = mask, found
        return list(found)


def polygons_differ(a: ConvexPolygon, b: ConvexPolygon, tolerance: float) -> bool:
    """Whether some vertex of either polygon is farther than ``tolerance`` (m) from the
    other's boundary (a symmetric Hausdorff test on the vertices)."""
    if a is b:  # a stream's reused outline (ObstacleDetector ``reuse``)
        return False
    for p, q in ((a, b), (b, a)):
        for v in p.vertices:
            if abs(q.margin(v)) > tolerance:
                return True
    return False


@dataclass(frozen=True)
class TrackedObstacle:
    """An obstacle with a stable id."""

    id: int
    polygon: ConvexPolygon


class ObstacleTracker:
    """Gives detected obstacles ids that stay the same from frame to frame.

    Each frame's polygons are matched greedily to the known obstacles by centroid distance
    (at most ``match_distance`` m); unmatched polygons get new ids; an obstacle unseen for
    more than ``forget_after`` consecutive frames is dropped (so one frame in which the robot
    hides an obstacle does not make it vanish).
    """

    def __init__(self, match_distance: float = 0.15, forget_after: int = 5) -> None:
        if match_distance <= 0 or forget_after < 0:
            raise VisionError("match_distance must be > 0 and forget_after >= 0")
        self.match_distance = float(match_distance)
        self.forget_after = int(forget_after)
        self._tracks: dict[int, tuple[ConvexPolygon, int]] = {}
        self._next = 0

    def update(self, polygons: Sequence[ConvexPolygon]) -> list[TrackedObstacle]:
        """Match this frame's ``polygons``; return the current obstacles sorted by id."""
        ids = list(self._tracks)
        pairs: list[tuple[float, int, int]] = []
        for j, p in enumerate(polygons):
            for tid in ids:
                d = float(np.hypot(*(p.centroid - self._tracks[tid][0].centroid)))
                if d <= self.match_distance:
                    pairs.append((d, tid, j))
        pairs.sort()
        used_t: set[int] = set()
        used_p: set[int] = set()
        for _, tid, j in pairs:
            if tid in used_t or j in used_p:
                continue
            used_t.add(tid)
            used_p.add(j)
            self._tracks[tid] = (polygons[j], 0)
        for tid in ids:
            if tid not in used_t:
                poly, missed = self._tracks[tid]
                if missed + 1 > self.forget_after:
                    del self._tracks[tid]
                else:
                    self._tracks[tid] = (poly, missed + 1)
        for j, p in enumerate(polygons):
            if j not in used_p:
                self._tracks[self._next] = (p, 0)
                self._next += 1
        return [TrackedObstacle(t, self._tracks[t][0]) for t in sorted(self._tracks)]
