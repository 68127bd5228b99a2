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
from hierplan.vision.calibration import Calibration
from hierplan.vision.errors import VisionError

__all__ = ["ObstacleDetector", "ObstacleTracker", "TrackedObstacle", "polygons_differ"]

FloatArray = NDArray[np.float64]
ImageU8 = NDArray[np.uint8]
#: ``cv2.split`` of a BGR image.
Channels = Sequence[Any]


def _ring_index(
    lengths: Sequence[int],
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """For polygons stored back to back: each vertex's next and previous index within its own
    polygon, and the start index of every polygon."""
    ln = np.asarray(lengths, dtype=np.intp)
    starts = np.concatenate([[0], np.cumsum(ln)[:-1]]).astype(np.intp)
    idx = np.arange(int(ln.sum()), dtype=np.intp)
    start_of = np.repeat(starts, ln)
    pos = idx - start_of
    size = np.repeat(ln, ln)
    nxt = start_of + (pos + 1) % size
    prv = start_of + (pos - 1) % size
    return nxt, prv, starts


def _offset_convex(pts: FloatArray, lengths: Sequence[int], d: float) -> FloatArray:
    """Move every edge of the convex polygons stored back to back in ``pts`` (vertex counts
    ``lengths``) outward by ``d`` (mitred corners), all polygons in one vectorised pass."""
    if d == 0 or len(pts) == 0:
        return pts
    nxt, prv, starts = _ring_index(lengths)
    e = pts[nxt] - pts
    ln = np.sqrt((e * e).sum(axis=1))
    ln[ln == 0] = 1.0
    normal = np.empty_like(e)
    normal[:, 0] = e[:, 1] / ln
    normal[:, 1] = -e[:, 0] / ln
    # (e_y, -e_x) points outward for loops of positive signed area (as computed from the raw
    # coordinates); flip the normals of the others.
    cross = pts[:, 0] * pts[nxt, 1] - pts[nxt, 0] * pts[:, 1]
    area2 = np.add.reduceat(cross, starts)
    sign = np.where(np.repeat(area2, np.asarray(lengths)) < 0, -1.0, 1.0)
    normal *= sign[:, None]
    prev = normal[prv]  # the edge ending at vertex i
    denom = np.maximum(1.0 + (prev * normal).sum(axis=1), 0.3)  # cap very sharp mitres
    return np.asarray(pts + (d / denom)[:, None] * (prev + normal), dtype=np.float64)


class ObstacleDetector:
    """Finds near-black convex obstacles in BGR frames taken through ``calibration``.

    ``dark_ratio``: brightness ratio to the local floor below which a pixel is an obstacle;
    ``min_area``: smallest obstacle kept (m^2); ``simplify_px``: Douglas-Peucker tolerance (px);
    ``edge_offset_px``: outward correction of the hull (px); ``floor_cell``: downsampling factor
    of the floor estimate (px); obstacles up to about ``7 * floor_cell`` pixels across are
    measured against the true floor.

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
        w, h = calibration.image_size
        centre = calibration.pixel_to_world([[(w - 1) / 2.0, (h - 1) / 2.0]])[0]
        ppm = calibration.pixels_per_metre(centre)
        self.min_area_px = float(min_area) * ppm * ppm
        self._small = (max(w // self.floor_cell, 1), max(h // self.floor_cell, 1))
        self._kernel = np.ones((7, 7), np.uint8)
        self._roi: ImageU8 | None = None
        if calibration.field is not None:
            fw, fh = calibration.field
            corners = calibration.world_to_pixel(np.array([[0, 0], [fw, 0], [fw, fh], [0, fh]]))
            roi = np.zeros((h, w), np.uint8)
            cv2.fillPoly(roi, [np.round(corners * 16).astype(np.int32)], 255, cv2.LINE_8, 4)
            self._roi = roi

    def mask(self, image: ImageU8, channels: Channels | None = None) -> ImageU8:
        """The obstacle mask (uint8, 255 = obstacle) of a BGR frame."""
        b, g, r = channels if channels is not None else cv2.split(image)
        v = cv2.max(cv2.max(b, g), r)
        w, h = self.calibration.image_size
        small = cv2.resize(v, self._small, interpolation=cv2.INTER_AREA)
        floor = cv2.dilate(small, self._kernel)
        thr = cv2.resize(
            cv2.convertScaleAbs(floor, alpha=self.dark_ratio),
            (w, h),
            interpolation=cv2.INTER_LINEAR,
        )
        m = cv2.compare(v, thr, cv2.CMP_LT)
        if self._roi is not None:
            m = cv2.bitwise_and(m, self._roi)
        return np.asarray(m, dtype=np.uint8)

    def _outlines(self, mask: ImageU8) -> list[NDArray[np.int32]]:
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        out: list[NDArray[np.int32]] = []
        for c in contours:
            if len(c) < 3 or cv2.contourArea(c) < self.min_area_px:
                continue
            hull = cv2.convexHull(c)
            if self.simplify_px > 0:
                hull = cv2.convexHull(cv2.approxPolyDP(hull, self.simplify_px, True))
            if len(hull) >= 3:
                out.append(np.asarray(hull, dtype=np.int32).reshape(-1, 2))
        return out

    def _corrected(self, image: ImageU8, channels: Channels | None) -> tuple[FloatArray, list[int]]:
        outlines = self._outlines(self.mask(image, channels))
        if not outlines:
            return np.empty((0, 2)), []
        lengths = [len(o) for o in outlines]
        pts = np.concatenate(outlines).astype(np.float64)
        return _offset_convex(pts, lengths, self.edge_offset_px), lengths

    def detect_pixels(self, image: ImageU8, channels: Channels | None = None) -> list[FloatArray]:
        """Obstacle outlines in pixels (convex, simplified, edge-corrected), one n x 2 per blob."""
        pts, lengths = self._corrected(image, channels)
        return np.split(pts, np.cumsum(lengths)[:-1]) if lengths else []

    def detect(self, image: ImageU8, channels: Channels | None = None) -> list[ConvexPolygon]:
        """Obstacles in ``image`` as convex polygons in ``map`` (m), largest first.
        ``channels``: ``cv2.split(image)`` if the caller already has it."""
        pts, lengths = self._corrected(image, channels)
        if not lengths:
            return []
        # One homography pass for all outlines; the image -> floor map preserves convexity
        # (the field lies on one side of the horizon) but flips orientation: normalise to ccw.
        world = self.calibration.pixel_to_world(pts)
        nxt, _, starts = _ring_index(lengths)
        e = world[nxt] - world
        cross = world[:, 0] * world[nxt, 1] - world[nxt, 0] * world[:, 1]
        areas = 0.5 * np.add.reduceat(cross, starts)
        a = np.empty_like(e)
        a[:, 0], a[:, 1] = e[:, 1], -e[:, 0]
        norm = np.sqrt((a * a).sum(axis=1))
        norm[norm == 0] = np.inf
        a /= norm[:, None]
        a *= np.where(np.repeat(areas, lengths) < 0, -1.0, 1.0)[:, None]
        b = (a * world).sum(axis=1)
        polys: list[ConvexPolygon] = []
        kept: list[int] = []
        for k, (s0, n) in enumerate(zip(starts.tolist(), lengths, strict=True)):
            if abs(areas[k]) <= 1e-6:
                continue  # a degenerate sliver: not an obstacle
            kept.append(k)
            v, ak, bk = world[s0 : s0 + n], a[s0 : s0 + n], b[s0 : s0 + n]
            if areas[k] < 0:
                # Reverse to ccw; edge i of the reversed loop is edge n-2-i of the original.
                v = v[::-1].copy()
                order = (np.arange(n - 2, -2, -1)) % n
                ak, bk = ak[order], bk[order]
            polys.append(ConvexPolygon(vertices=v, A=ak, b=bk))
        by_size = np.argsort(-np.abs(areas[kept]), kind="stable").tolist() if kept else []
        return [polys[i] for i in by_size]


def polygons_differ(a: ConvexPolygon, b: ConvexPolygon, tolerance: float) -> bool:
    """Whether some vertex of either polygon is farther than ``tolerance`` (m) from the
    other's boundary (a symmetric Hausdorff test on the vertices)."""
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
