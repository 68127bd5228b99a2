"""Obstacle detection (near-black regions -> convex pieces in ``map`` whose union contains
each region's obstacle up to a stated bound) and id tracking with persistence.

Brightness is the max of B, G, R; the local floor brightness is a dilated (max-filtered)
low-resolution copy of the image, so every level below is relative to the floor and
independent of uneven lighting. Two levels, as fractions of the floor:

- the *edge* level ``edge_ratio`` (0.8: about 20 % of the floor-to-obstacle contrast, the light
  side of the edge profile): every pixel darker than this is touched by an obstacle, so
  partially covered (anti-aliased or blurred) edge pixels count;
- the *seed* level ``dark_ratio`` (0.62: about 40 % of the contrast): an 8-connected region
  dark at the edge level is an obstacle when at least two of its pixels are dark at this level.

The robot's grey top (73 % of the floor) is dark at the edge level. When the caller gives the
robot's centre in pixels, nothing inside its top (the robot's radius less 1 cm of pose error)
counts, and in the ring beyond it (to 2 px past the radius: the top's blur) only pixels dark
at the seed level; without a pose its top alone never holds two seed pixels, but may join an
obstacle it touches. There is no area threshold: a region of any size
is reported, and specks of noise are left to the tracker's persistence
(:class:`~hierplan.vision.tracking.ObstacleTracker`, re-exported here).

Each region's outline comes from the sub-pixel points where the brightness crosses the
region's *mid level*, half-way between the local floor and the region's darkest (3 x 3 mean)
brightness: for a straight edge blurred by any symmetric blur that is the edge itself, and
for a region narrower than the blur (whose darkest is lighter) it lies outside the edge. The
points, ordered along the region's boundary, become a polygon of fitted lines
(:func:`hierplan.vision.outline.refine_loop`: corners restored where the lines meet, a
blurred wedge's tip where its edges meet, each line pushed out by its own uncertainty); the
blur sigma it needs is measured in each frame from the edges. A polygon with no pocket deeper
than ``convex_tol_px`` is published as its hull; a non-convex one (an L, a U, touching
obstacles merged in the image) as convex pieces whose union it is. A region whose mid-level
points span less than ``small_px`` across (or whose polygon is not simple) is outlined by
the hull of its edge points and boundary pixels, pushed out by ``coarse_push_px``. Pieces
are mapped to the floor through the calibration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Polygon

from hierplan.geometry import ConvexPolygon
from hierplan.vision import native as _native
from hierplan.vision.calibration import Calibration
from hierplan.vision.errors import VisionError
from hierplan.vision.outline import blur_from_step, convex_pieces, refine_loop, signed_area
from hierplan.vision.tracking import ObstacleTracker, TrackedObstacle

__all__ = ["ObstacleDetector", "ObstacleTracker", "TrackedObstacle", "polygons_differ"]

FloatArray = NDArray[np.float64]
#: Head-on edge crossings needed to measure the blur in a frame.
_MIN_BLUR_SAMPLES = 20
#: The robot's position error (m) allowed for when its top is masked out.
_POSE_ERROR = 0.01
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


def _order_along(chain: FloatArray, points: FloatArray) -> FloatArray | None:
    """``points`` within 2 px of the closed pixel ``chain`` (L x 2, in order), sorted by
    where along the chain they lie; ``None`` if fewer than six are."""
    d2 = ((points[:, None, :] - chain[None, :, :]) ** 2).sum(axis=2)
    near = np.argmin(d2, axis=1)
    ok = d2[np.arange(len(points)), near] <= 4.0
    if int(ok.sum()) < 6:
        return None
    pts, near = points[ok], near[ok]
    tangent = np.roll(chain, -1, axis=0) - np.roll(chain, 1, axis=0)
    tangent /= np.maximum(np.hypot(*tangent.T), 1e-9)[:, None]
    along = ((pts - chain[near]) * tangent[near]).sum(axis=1)
    key = near + 0.5 * np.clip(along, -0.99, 0.99)
    out: FloatArray = pts[np.argsort(key, kind="stable")]
    return out


def _box(pts: NDArray[np.float32]) -> FloatArray:
    """The bounding box (4 x 2, px) of boundary points whose hull is degenerate (a line or a
    point), widened to half a pixel each side."""
    lo = pts.min(axis=0).astype(np.float64) - 0.5
    hi = pts.max(axis=0).astype(np.float64) + 0.5
    return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])


def _to_polygon(world: list[tuple[float, float]]) -> tuple[ConvexPolygon, float] | None:
    """A counter-clockwise :class:`ConvexPolygon` with its half-planes from the convex loop
    ``world`` (either orientation) and its area, or ``None`` if degenerate."""
    n = len(world)
    area2 = 0.0
    for i in range(n):
        x0, y0 = world[i]
        x1, y1 = world[(i + 1) % n]
        area2 += x0 * y1 - x1 * y0
    if abs(area2) <= 2e-12:
        return None  # degenerate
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
    """Finds near-black obstacles in BGR frames taken through ``calibration`` and returns
    outlines (convex pieces per obstacle) that contain them up to ``outline_bound`` (see the
    module docstring for the classification and the outlines).

    The bound: ``outline_bound`` (m) is how far a real obstacle may still reach beyond its
    published pieces: ``residual_px`` (what the edge model may miss: blur at sharp tips,
    the floor estimate) at the field's largest pixel (``metres_per_px[0]``, from
    :meth:`Calibration.jacobian_pixel_to_world`) plus ``localisation_margin`` (m, e.g. for
    the calibration's error). Consumers grow the pieces by it. Each fitted edge is already
    pushed out by three times its fit's prediction error plus ``grow_px``.

    What is measured on the project's renderer (bench/bench_vision.py; the guarantees
    tested in test/core/vision/test_obstacles.py), for blur 0.7-1.0 px, noise 2-4 grey
    levels, lighting gradients of +-20 % and perspective up to 0.1: at 1.17 cm/px no vertex
    of a triangle whose smallest angle is >= 40 degrees lies outside its outline grown by
    the bound, one of 30 degrees at most 1 cm; at 2.4 cm/px (obstacles of 4-10 px) corners
    of small obstacles may lie up to 2 cm out. A region narrower than 3 px is still
    reported when two of its pixels reach the seed level (a 4 x 2 cm triangle at 1.17 cm/px
    is, and contained up to the bound).

    ``reuse``: in a stream, :meth:`detect` returns the previous outlines again when the dark
    mask has not changed since the frame they were measured on: no 2 x 2-pixel block of the
    mask flipped (pixel noise only flips isolated pixels along the edges; anything
    that covers, uncovers, adds or moves an obstacle by two pixels or more flips whole
    blocks). The mask itself is computed from every frame. ``reused`` and ``measured`` count
    the two outcomes.

    ``native``: map the pieces to polygons with the C kernel of :mod:`hierplan.vision.native`
    (``None``: when it can be built and loaded; ``True``: required; ``False``: plain Python,
    the reference). Both give the same polygons (to rounding).

    Raises:
        VisionError: a parameter out of range.
    """

    def __init__(
        self,
        calibration: Calibration,
        dark_ratio: float = 0.62,
        edge_ratio: float = 0.8,
        blur_px: float = 1.0,
        robot_radius: float = 0.09,
        localisation_margin: float = 0.0,
        simplify_px: float = 0.35,
        grow_px: float = 0.0,
        residual_px: float = 0.25,
        floor_cell: int = 8,
        reuse: bool = False,
        native: bool | None = None,
    ) -> None:
        if not 0 < dark_ratio < 1:
            raise VisionError(f"dark_ratio must be in (0, 1), got {dark_ratio}")
        if not dark_ratio <= edge_ratio < 1:
            raise VisionError(f"edge_ratio must be in [dark_ratio, 1), got {edge_ratio}")
        if not (math.isfinite(robot_radius) and robot_radius >= 0):
            raise VisionError(f"robot_radius must be finite and >= 0, got {robot_radius}")
        for name, val in (
            ("blur_px", blur_px),
            ("localisation_margin", localisation_margin),
            ("simplify_px", simplify_px),
            ("grow_px", grow_px),
            ("residual_px", residual_px),
        ):
            if not (math.isfinite(val) and val >= 0):
                raise VisionError(f"{name} must be finite and >= 0, got {val}")
        if not 2 <= floor_cell <= 32:
            raise VisionError(f"floor_cell must be in [2, 32], got {floor_cell}")
        self.calibration = calibration
        self.dark_ratio = float(dark_ratio)
        self.edge_ratio = float(edge_ratio)
        self.robot_radius = float(robot_radius)
        self.blur_px = float(blur_px)
        self.localisation_margin = float(localisation_margin)
        self.simplify_px = float(simplify_px)
        self.grow_px = float(grow_px)
        self.residual_px = float(residual_px)
        #: How far (px) the coarse line of an edge without enough edge points is pushed out.
        self.coarse_push_px = 1.0
        #: Regions whose edge points span less than this (px) across are outlined by their
        #: pushed-out hull.
        self.small_px = 3.0
        #: The blur sigma (px) measured on the last frame whose outlines were measured
        #: (``None``: too few edges; ``blur_px`` stood in).
        self.blur_measured: float | None = None
        self._blur = self.blur_px
        #: A polygon whose pockets are all shallower than this (px) is published as its hull.
        self.convex_tol_px = 0.4
        self.floor_cell = int(floor_cell)
        self.reuse = bool(reuse)
        self.reused = 0
        self.measured = 0
        w, h = calibration.image_size
        if calibration.field is not None:
            fw, fh = calibration.field
            gx, gy = np.meshgrid(np.linspace(0.0, fw, 5), np.linspace(0.0, fh, 5))
            probe = calibration.world_to_pixel(np.column_stack([gx.ravel(), gy.ravel()]))
        else:
            gu, gv = np.meshgrid(np.linspace(0.0, w - 1.0, 5), np.linspace(0.0, h - 1.0, 5))
            probe = np.column_stack([gu.ravel(), gv.ravel()])
        sv = np.array(
            [np.linalg.svd(calibration.jacobian_pixel_to_world(p), compute_uv=False) for p in probe]
        )
        #: Largest and smallest floor length of one pixel step over the field (m/px).
        self.metres_per_px = (float(sv.max()), float(sv.min()))
        #: What a published outline may miss of its obstacle, px (``residual_px``).
        self.outline_bound_px = self.residual_px
        #: The bound on the floor (m): ``residual_px`` where a pixel is largest, plus the
        #: ``localisation_margin``; consumers grow the outlines by it.
        self.outline_bound = self.residual_px * self.metres_per_px[0] + self.localisation_margin
        # The robot's top plus its blur (2 px), at the field's finest pixel.
        self._robot_px = self.robot_radius / self.metres_per_px[1] + 2.0
        self._robot_in_px = max(self.robot_radius - _POSE_ERROR, 0.0) / self.metres_per_px[0]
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
        self._seed_thr = np.empty((h, w), np.uint8)
        self._labels: NDArray[np.int32] = np.zeros((h, w), np.int32)
        self._floor: ImageU8 = np.zeros(self._small[::-1], np.uint8)
        self._count = 0
        self._diff = np.empty((h, w), np.uint8)
        self._pairs = np.empty((h - 1, w), np.uint8)
        self._blocks = np.empty((h - 1, w - 1), np.uint8)
        self._ref_mask: ImageU8 | None = None
        # The robot's disc and ring (top row, left column, mask) in this and the reference
        # frame, where the edge level is the robot's.
        self._robot_disc: tuple[int, int, ImageU8] | None = None
        self._ref_disc: tuple[int, int, ImageU8] | None = None
        self._ref_groups: list[tuple[ConvexPolygon, ...]] = []

    def _edge_mask(
        self, image: ImageU8, channels: Channels | None, robot_px: tuple[float, float] | None
    ) -> ImageU8:
        """Pixels dark at the edge level (the robot's neighbourhood at its own level), in the
        field; the brightness and the level stay in the detector's buffers."""
        b, g, r = channels if channels is not None else cv2.split(image)
        v = cv2.max(b, g, dst=self._v)
        v = cv2.max(v, r, dst=self._v)
        # Area averaging by halves first: the same cell means (up to rounding), but OpenCV's
        # 2x area path is several times faster than a direct 8x one.
        half = cv2.resize(v, self._half, interpolation=cv2.INTER_AREA)
        small = cv2.resize(half, self._small, interpolation=cv2.INTER_AREA)
        floor = cv2.dilate(small, self._kernel)
        self._floor = np.asarray(floor, dtype=np.uint8)
        size = self.calibration.image_size
        thr = cv2.resize(
            cv2.convertScaleAbs(floor, alpha=self.edge_ratio),
            size,
            dst=self._thr,
            interpolation=cv2.INTER_LINEAR,
        )
        self._robot_disc = None
        if robot_px is not None:
            # The robot's grey top is dark at the edge level: around it a darker level.
            w, h = size
            rr = self._robot_px
            u0, v0 = max(int(robot_px[0] - rr), 0), max(int(robot_px[1] - rr), 0)
            u1, v1 = min(int(robot_px[0] + rr) + 2, w), min(int(robot_px[1] + rr) + 2, h)
            if u1 > u0 and v1 > v0:
                disc = np.zeros((v1 - v0, u1 - u0), np.uint8)
                centre = (round((robot_px[0] - u0) * 16), round((robot_px[1] - v0) * 16))
                cv2.circle(disc, centre, round(rr * 16), 255, -1, cv2.LINE_8, 4)
                near = cv2.convertScaleAbs(
                    thr[v0:v1, u0:u1], alpha=self.dark_ratio / self.edge_ratio
                )
                # Inside the robot's top (less the pose's error) nothing is an obstacle.
                cv2.circle(near, centre, round(self._robot_in_px * 16), 0, -1, cv2.LINE_8, 4)
                np.copyto(thr[v0:v1, u0:u1], near, where=disc > 0)
                self._robot_disc = (v0, u0, disc)
        m = cv2.compare(v, thr, cv2.CMP_LT)
        if self._roi is not None:
            m = cv2.bitwise_and(m, self._roi, dst=m)
        return np.asarray(m, dtype=np.uint8)

    def _regions(self, edge: ImageU8) -> ImageU8:
        """``edge`` without the regions that hold fewer than two seed pixels; labels the
        regions (kept in the detector's buffers). Call right after :meth:`_edge_mask`."""
        count, labels = cv2.connectedComponents(edge, connectivity=8, ltype=cv2.CV_32S)
        self._labels, self._count = np.asarray(labels, dtype=np.int32), int(count)
        if count <= 1:
            return edge
        seed_thr = cv2.resize(
            cv2.convertScaleAbs(self._floor, alpha=self.dark_ratio),
            self.calibration.image_size,
            dst=self._seed_thr,
            interpolation=cv2.INTER_LINEAR,
        )
        seeds = cv2.bitwise_and(cv2.compare(self._v, seed_thr, cv2.CMP_LT), edge)
        # Two seed pixels: a lone pixel of noise on the robot's top is not a seed.
        keep = np.bincount(self._labels[seeds > 0], minlength=count) >= 2
        keep[0] = False
        if keep[1:].all():
            return edge
        # A region without seeds (the robot's top when its pose is unknown): dropped.
        self._labels = np.where(keep[self._labels], self._labels, 0).astype(np.int32)
        return np.where(keep[labels], np.uint8(255), np.uint8(0))

    def mask(
        self,
        image: ImageU8,
        channels: Channels | None = None,
        robot_px: tuple[float, float] | None = None,
    ) -> ImageU8:
        """The obstacle mask (uint8, 255 = obstacle) of a BGR frame (a new array): the dark
        regions at the edge level that hold two pixels dark at the seed level, around the
        robot centred at pixel ``robot_px`` (if known) only pixels below half the floor."""
        return self._regions(self._edge_mask(image, channels, robot_px))

    def _unchanged(self, mask: ImageU8) -> bool:
        """Whether no 2 x 2 block of ``mask`` differs from the reference mask outside the
        robot's top and ring in either frame (where the robot, not an obstacle, changes the
        level: an obstacle reaching in there reaches beyond it too)."""
        ref = self._ref_mask
        if ref is None:
            return False
        d = cv2.bitwise_xor(mask, ref, dst=self._diff)
        for disc in (self._robot_disc, self._ref_disc):
            if disc is not None:
                v0, u0, m = disc
                view = d[v0 : v0 + m.shape[0], u0 : u0 + m.shape[1]]
                view[m > 0] = 0
        pairs = cv2.bitwise_and(d[:-1, :], d[1:, :], dst=self._pairs)  # a pixel and the one below
        blocks = cv2.bitwise_and(pairs[:, :-1], pairs[:, 1:], dst=self._blocks)  # ... and right
        return not cv2.hasNonZero(blocks)

    def _edge_points(self, mask: ImageU8) -> tuple[FloatArray, NDArray[np.int32]]:
        """The sub-pixel points (px, m x 2) where the brightness crosses each region's mid
        level, half-way between the local floor and the region's darkest (3 x 3 mean)
        brightness, between 4-neighbours of which at least one is in ``mask``; and the
        region label of each point. Valid only right after :meth:`mask` of the same frame."""
        labels = self._labels
        v = self._v.astype(np.float32)
        floor = cv2.resize(
            self._floor.astype(np.float32),
            self.calibration.image_size,
            interpolation=cv2.INTER_LINEAR,
        )
        mean3 = cv2.blur(self._v, (3, 3))
        darkest = np.full(self._count, 255.0, np.float32)
        inside = labels > 0
        np.minimum.at(darkest, labels[inside], mean3[inside].astype(np.float32))
        dark = mask > 0
        h, w = dark.shape
        xs: list[FloatArray] = []
        ys: list[FloatArray] = []
        ls: list[NDArray[np.int32]] = []
        steps: list[FloatArray] = []
        for axis in (1, 0):
            a = (slice(None), slice(None, -1)) if axis == 1 else (slice(None, -1), slice(None))
            c = (slice(None), slice(1, None)) if axis == 1 else (slice(1, None), slice(None))
            r, q = np.nonzero(dark[a] | dark[c])
            r2, q2 = (r, q + 1) if axis == 1 else (r + 1, q)
            lab = np.maximum(labels[r, q], labels[r2, q2])
            level = 0.25 * (floor[r, q] + floor[r2, q2]) + 0.5 * darkest[lab]
            v0, v1 = v[r, q] - level, v[r2, q2] - level
            cut = (v0 * v1 < 0) | ((v0 == 0) & (v1 != 0))
            t = v0[cut] / (v0[cut] - v1[cut])
            r, q, lab = r[cut], q[cut], lab[cut]
            r2, q2 = r2[cut], q2[cut]
            # The blur: from the step across pairs that cross an edge nearly head-on (the
            # brightness across the pair's direction changes by under a quarter as much).
            inner = (r >= 1) & (q >= 1) & (r2 < h - 1) & (q2 < w - 1)
            ri, qi, r2i, q2i = r[inner], q[inner], r2[inner], q2[inner]
            if axis == 1:
                across = v[ri + 1, qi] + v[r2i + 1, q2i] - v[ri - 1, qi] - v[r2i - 1, q2i]
            else:
                across = v[ri, qi + 1] + v[r2i, q2i + 1] - v[ri, qi - 1] - v[r2i, q2i - 1]
            step = np.abs(v[r2i, q2i] - v[ri, qi])
            contrast = 0.5 * (floor[ri, qi] + floor[r2i, q2i]) - darkest[lab[inner]]
            head_on = (np.abs(across) < step) & (contrast > 20.0)
            steps.append(step[head_on] / contrast[head_on])
            if axis == 1:
                xs.append((q + t).astype(np.float64))
                ys.append(r.astype(np.float64))
            else:
                xs.append(q.astype(np.float64))
                ys.append((r + t).astype(np.float64))
            ls.append(lab)
        pts = np.column_stack([np.concatenate(xs), np.concatenate(ys)])
        ratio = np.concatenate(steps)
        self.blur_measured = (
            blur_from_step(float(np.median(ratio))) if len(ratio) >= _MIN_BLUR_SAMPLES else None
        )
        return pts, np.concatenate(ls).astype(np.int32)

    def _outlines(self, mask: ImageU8) -> list[list[FloatArray]]:
        """Per dark region its outline as convex pieces (px, each n x 2 float64, grown to
        contain the region's obstacle); valid only right after :meth:`mask` of the same
        frame."""
        if self._count <= 1 or not cv2.hasNonZero(mask):
            return []
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        pts, lab = self._edge_points(mask)
        measured = self.blur_measured
        # An under-estimate would cut tips: the measurement's spread is a few per cent.
        self._blur = self.blur_px if measured is None else 1.05 * measured + 0.02
        order = np.argsort(lab, kind="stable")
        lab, pts = lab[order], pts[order]
        starts = np.searchsorted(lab, np.arange(self._count + 1))
        out: list[list[FloatArray]] = []
        for contour in contours:
            x0, y0 = contour[0, 0]
            label = int(self._labels[y0, x0])
            group = pts[starts[label] : starts[label + 1]]
            out.append(self._region_outline(np.asarray(contour, dtype=np.int32), group))
        return out

    def _region_outline(self, contour: NDArray[np.int32], points: FloatArray) -> list[FloatArray]:
        """The convex pieces (px) of one region from its boundary ``contour`` (pixel centres,
        in order) and its mid-level edge ``points`` (any order)."""
        pix = contour.reshape(-1, 2).astype(np.float64)
        across = min(cv2.minAreaRect(points.astype(np.float32))[1]) if len(points) >= 3 else 0.0
        if len(points) >= 6 and across >= self.small_px:
            loop = _order_along(pix, points)
            poly = (
                None
                if loop is None
                else refine_loop(
                    loop, blur_px=self._blur, grow_px=self.grow_px, eps_px=self.simplify_px
                )
            )
            if poly is not None:
                pieces = self._pieces(poly)
                if pieces is not None:
                    return pieces
            # Too irregular for fitted edges: if concave (a U, which its hull would close),
            # the boundary pixels' loop, pushed out.
            ring = Polygon(cv2.approxPolyDP(contour, 0.3, True).reshape(-1, 2))
            if (
                len(ring.exterior.coords) >= 4
                and ring.is_valid
                and ring.convex_hull.area > 1.15 * ring.area
            ):
                # A boundary pixel's centre lies at most 0.5 px inside the edge (the next
                # pixel out is lighter than the edge level); the simplification may cut 0.3.
                grown = ring.buffer(0.8, join_style="mitre", mitre_limit=2.0)
                if isinstance(grown, Polygon) and grown.is_valid and not grown.is_empty:
                    edge = np.asarray(grown.simplify(0.1).exterior.coords, dtype=np.float64)
                    pieces = self._pieces(edge[:-1]) if len(edge) >= 4 else None
                    if pieces is not None:
                        return pieces
        # Small: the hull of the edge points and the boundary pixels' centres, pushed out.
        cloud = np.concatenate([pix, points]).astype(np.float32)
        hull = cv2.convexHull(cloud).reshape(-1, 2).astype(np.float64)
        if len(hull) < 3 or abs(signed_area(hull)) < 1e-6:
            return [_box(cloud)]
        return [np.array(_offset_convex(hull.tolist(), self.coarse_push_px))]

    def _pieces(self, poly: FloatArray) -> list[FloatArray] | None:
        """``poly`` as convex pieces: its hull when no pocket is deeper than
        ``convex_tol_px``; ``None`` when it is not a simple polygon."""
        if len(poly) < 3 or not np.all(np.isfinite(poly)):
            return None
        shape = Polygon(poly)
        if not shape.is_valid or shape.area <= 0:
            return None
        hull = cv2.convexHull(poly.astype(np.float32)).reshape(-1, 2).astype(np.float64)
        if signed_area(hull) < 0:
            hull = hull[::-1].copy()
        e = np.roll(hull, -1, axis=0) - hull
        nrm = np.column_stack([e[:, 1], -e[:, 0]]) / np.maximum(np.hypot(*e.T), 1e-12)[:, None]
        depth = ((hull * nrm).sum(axis=1)[None, :] - poly @ nrm.T).min(axis=1)
        if float(depth.max()) <= self.convex_tol_px:
            return [hull]
        return convex_pieces(poly)

    def detect_pixels(
        self,
        image: ImageU8,
        channels: Channels | None = None,
        robot_px: tuple[float, float] | None = None,
    ) -> list[list[FloatArray]]:
        """Published obstacle outlines in pixels: per region its convex pieces (n x 2)."""
        return self._outlines(self.mask(image, channels, robot_px))

    def detect(
        self,
        image: ImageU8,
        channels: Channels | None = None,
        robot_px: tuple[float, float] | None = None,
    ) -> list[ConvexPolygon]:
        """All convex pieces of :meth:`detect_obstacles`, one list."""
        return [p for group in self.detect_obstacles(image, channels, robot_px) for p in group]

    def detect_obstacles(
        self,
        image: ImageU8,
        channels: Channels | None = None,
        robot_px: tuple[float, float] | None = None,
    ) -> list[tuple[ConvexPolygon, ...]]:
        """Obstacles in ``image``, largest first, each as the convex polygons in ``map`` (m)
        whose union contains it as the class docstring states.
        ``channels``: ``cv2.split(image)`` if the caller already has it; ``robot_px``: the
        robot's centre (px) in this frame, if known (its top is then never an obstacle)."""
        edge = self._edge_mask(image, channels, robot_px)
        if self.reuse and self._unchanged(edge):
            self.reused += 1
            return list(self._ref_groups)
        self.measured += 1
        outlines = self._outlines(self._regions(edge))
        flat = [p for group in outlines for p in group]
        owner = [g for g, group in enumerate(outlines) for _ in group]
        polys: list[tuple[ConvexPolygon, float]] = []
        keep: list[int] = []
        if self._lib is not None and flat:
            for v, a, b, area, k in _native.hulls_to_polygons(self._lib, flat, 0.0, self._h):
                polys.append((ConvexPolygon(vertices=v, A=a, b=b), area))
                keep.append(k)
        else:
            h = self._hinv
            for k, piece in enumerate(flat):
                world: list[tuple[float, float]] = []
                for u, v in piece.tolist():
                    # The homography preserves convexity on the field's side of the horizon.
                    q = h[2][0] * u + h[2][1] * v + h[2][2]
                    world.append(
                        (
                            (h[0][0] * u + h[0][1] * v + h[0][2]) / q,
                            (h[1][0] * u + h[1][1] * v + h[1][2]) / q,
                        )
                    )
                got = _to_polygon(world)
                if got is not None:
                    polys.append(got)
                    keep.append(k)
        pieces: dict[int, list[tuple[ConvexPolygon, float]]] = {}
        for (poly, area), k in zip(polys, keep, strict=True):
            pieces.setdefault(owner[k], []).append((poly, area))
        groups = sorted(pieces.values(), key=lambda ps: -sum(a for _, a in ps))
        found = [tuple(p for p, _ in sorted(ps, key=lambda pa: -pa[1])) for ps in groups]
        if self.reuse:
            self._ref_mask, self._ref_groups = edge, found
            self._ref_disc = self._robot_disc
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
