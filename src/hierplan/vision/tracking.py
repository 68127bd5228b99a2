"""Multi-object tracking of the localiser's obstacle outlines: stable ids, persistence,
a constant-velocity Kalman filter per obstacle and a moving / static decision.

:class:`ObstacleTracker` takes one frame's detected obstacles at a time (each the convex pieces
of one outline, :meth:`~hierplan.vision.obstacles.ObstacleDetector.detect_obstacles`) with the
frame's stamp (s, the camera's clock; never a wall clock), and keeps one track per physical
obstacle:

- **association**: each track is predicted to the frame's stamp; a detection may join a
  track when its area-weighted centroid is within ``match_distance`` (m) of the prediction
  and either inside the ``gate_chi2`` Mahalanobis gate of the filter's innovation or the
  prediction lies inside the detection's pieces (overlap); among those pairs the assignment
  of least total Mahalanobis distance is taken (Hungarian). Confirmed tracks and detections
  left over get a second chance on shape: a detection overlapping a track's predicted outline,
  within ``match_distance`` and of an area within ``area_change`` of it, is paired by least
  total :meth:`ObstacleTracker.split_cost` (the track's position restarts there if outside its
  gate, as on a split). All pieces of a detection share its track's id (a concave obstacle
  stays one id).
- **births** are confirmed by persistence: a track is reported once it was seen in at least
  ``confirm`` of its last ``window`` updates (a speck of noise seen once never is);
- **deaths**: a confirmed track goes when missed in more than ``forget_after`` consecutive
  frames *and* for more than ``miss_timeout`` seconds (frame loss alone never kills a track,
  nor does one frame in which the robot hides an obstacle); a track whose predicted centroid
  lies inside some detection (two obstacles merged in the image) is not missed;
- **merges and splits**: a detection claimed by two or more confirmed tracks (a track claims
  the detection holding its predicted centroid, or else the one holding most of its predicted
  outline, at least ``merge_overlap`` of it) is one region of several obstacles. It updates
  none of their filters, outlines or moving / static decisions; each member lives on its
  prediction (a static track: its last outline, unmoved; a moving one: its filter) and is not
  missed. The merge lasts while exactly one detection comes from the last merged region
  (pieces holding at least ``merge_overlap`` of its area have their centroids inside it).
  When two or more do, the region split: the members and those detections are assigned by
  least total shape cost (:meth:`ObstacleTracker.split_cost`: outline area, bounding-box
  extent, overlap with each member's predicted outline, distance from its predicted
  centroid), area within a factor ``split_area_ratio``. A member whose split detection is
  outside its filter's gate restarts its position there (velocity kept, its variance reset to
  the prior). Members left over, and other tracks, go through the association above;
- **filter**: per track the state (x, y, vx, vy) in ``map`` with a constant-velocity model,
  white acceleration noise of spectral density ``accel_noise``^2 (m^2/s^3), and the centroid as
  the measurement. Its noise is ``measurement_sigma`` (m, per axis) for a freshly measured
  outline; an outline the detector reused (the frame's dark mask did not change since it was
  measured at t0) is the same measurement again, given that noise plus how far the track may
  have moved since, (|v|^2 + var v) (t - t0)^2: for a static track it is strong evidence of
  standing still, for a moving one it is soon weightless. The x and y axes share one 2 x 2
  covariance (isotropic noise), so the reported covariances are isotropic;
- **deformed** outlines (area more than ``area_change`` off the track's last good outline: the
  robot covering part of it, two obstacles merging in the image) keep the track alive but do
  not update its filter nor replace its outline; a shape that stays changed for
  ``reshape_after`` s becomes the track's outline (position re-initialised, velocity kept),
  unless it also covers another track's prediction (a merge);
- **moving / static**: a static track turns moving when the velocity's Mahalanobis distance
  from zero, ``v^T P_vv^-1 v``, exceeds ``moving_chi2`` *and* its speed is at least
  ``min_speed`` (m/s), both for ``moving_hold`` s; a moving track turns static when the
  distance falls below ``static_chi2`` or its speed below half ``min_speed``, for
  ``static_hold`` s (hysteresis);
- **outline**: a static track reports its last good outline as measured (never shifted by a
  noisy velocity); a moving one the latest outline measured in this frame, or else its last
  one translated to the filter's predicted position.

Frames with a stamp older than the last one (out of order) or equal to it (duplicated) change
nothing and are counted in :attr:`ObstacleTracker.dropped`; without a stamp the tracker counts
frames ``frame_period`` s apart. Every reported number is finite.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from hierplan.geometry import ConvexPolygon
from hierplan.vision.errors import VisionError

__all__ = ["ObstacleTracker", "Track", "TrackedObstacle"]

FloatArray = NDArray[np.float64]
#: Cost of a gated-out pair in the assignment (never chosen over a gated pair).
_NO_PAIR = 1e12


@dataclass(frozen=True)
class TrackedObstacle:
    """A convex piece of an obstacle with a stable id (the pieces of one non-convex obstacle
    share its id)."""

    id: int
    polygon: ConvexPolygon


@dataclass(frozen=True)
class Track:
    """One confirmed obstacle track at the stamp of the last update.

    ``pieces``: its outline (convex pieces in ``map``, m); ``position``: the filtered centroid
    (m); ``velocity`` (m/s); ``position_cov``, ``velocity_cov``: 2 x 2 row-major covariances
    (m^2, m^2/s^2); ``moving``: the moving / static decision; ``speed_chi2``: the velocity's
    squared Mahalanobis distance from zero; ``stamp``: the frame's stamp (s); ``age``: seconds
    since the track was born; ``measured``: whether this frame updated its filter.
    """

    id: int
    pieces: tuple[ConvexPolygon, ...]
    position: tuple[float, float]
    velocity: tuple[float, float]
    position_cov: tuple[float, float, float, float]
    velocity_cov: tuple[float, float, float, float]
    moving: bool
    speed_chi2: float
    stamp: float
    age: float
    measured: bool


class _State:
    """A track's mutable state (internal). The filter: ``x`` = (px, py, vx, vy); the covariance
    of each axis is [[pp, pv], [pv, vv]], the same for x and y."""

    __slots__ = ("area", "born", "confirmed", "deformed_since", "flip_since", "fresh_at", "hits", "id",
                 "last_seen", "measured", "merged", "missed", "moving", "pieces", "pieces_at", "pp",
                 "pv", "vv", "x")  # fmt: skip

    def __init__(
        self,
        tid: int,
        pieces: tuple[ConvexPolygon, ...],
        centre: FloatArray,
        area: float,
        stamp: float,
        pp: float,
        vv: float,
        confirmed: bool,
    ) -> None:
        self.id = tid
        self.pieces = pieces
        self.pieces_at = (float(centre[0]), float(centre[1]))  # filter position of ``pieces``
        self.area = area
        self.x = [float(centre[0]), float(centre[1]), 0.0, 0.0]
        self.pp, self.pv, self.vv = pp, 0.0, vv
        self.born = stamp
        self.fresh_at = stamp  # stamp of the last freshly measured (not reused) outline
        self.last_seen = stamp
        self.missed = 0
        self.hits = 1
        self.confirmed = confirmed
        self.moving = False
        self.flip_since: float | None = None  # when the pending moving/static switch began
        self.deformed_since: float | None = None
        self.measured = True
        self.merged = False  # one region with another track's obstacle in this frame


def _group(
    polygons: Sequence[ConvexPolygon], groups: Sequence[int]
) -> list[tuple[ConvexPolygon, ...]]:
    members: dict[int, list[ConvexPolygon]] = {}
    for k, p in enumerate(polygons):
        members.setdefault(groups[k] if groups else k, []).append(p)
    return [tuple(ps) for ps in members.values()]


def _centroid_area(pieces: Sequence[ConvexPolygon]) -> tuple[FloatArray, float]:
    """The area-weighted centroid (m) and the total area (m^2) of an obstacle's pieces."""
    if len(pieces) == 1:
        return np.asarray(pieces[0].centroid, dtype=np.float64), max(pieces[0].area, 1e-12)
    w = np.array([max(p.area, 1e-12) for p in pieces])
    c = np.array([p.centroid for p in pieces], dtype=np.float64)
    return np.asarray((c * w[:, None]).sum(axis=0) / w.sum(), dtype=np.float64), float(w.sum())


def _inside(point: Sequence[float], pieces: Sequence[ConvexPolygon]) -> bool:
    return any(p.contains(point) for p in pieces)


def _box(pieces: Sequence[ConvexPolygon]) -> FloatArray:
    """Axis-aligned bounding boxes, rows (xmin, ymin, xmax, ymax) in m: row 0 of the whole
    outline, row 1 + k of piece k."""
    each = np.array([[*p.vertices.min(axis=0), *p.vertices.max(axis=0)] for p in pieces])
    whole = [*each[:, :2].min(axis=0), *each[:, 2:].max(axis=0)]
    return np.vstack([whole, each])


def _extent(box: FloatArray) -> tuple[float, float]:
    """Width and height (m) of an outline with boxes ``box`` (:func:`_box`)."""
    return float(box[0, 2] - box[0, 0]), float(box[0, 3] - box[0, 1])


def _apart(a: FloatArray, b: FloatArray) -> bool:
    """Whether the outlines' whole boxes (row 0 of :func:`_box`) do not meet."""
    return bool(
        a[0, 0] >= b[0, 2] or b[0, 0] >= a[0, 2] or a[0, 1] >= b[0, 3] or b[0, 1] >= a[0, 3]
    )


def _overlap(
    a: Sequence[ConvexPolygon], b: Sequence[ConvexPolygon], abox: FloatArray, bbox: FloatArray
) -> float:
    """Area (m^2) of the overlap of two outlines, each a set of non-overlapping convex
    pieces with their boxes (:func:`_box`); only pieces whose boxes meet are clipped."""
    if _apart(abox, bbox):
        return 0.0
    pa, pb = abox[1:], bbox[1:]
    meet = (
        (pa[:, None, 0] < pb[None, :, 2])
        & (pb[None, :, 0] < pa[:, None, 2])
        & (pa[:, None, 1] < pb[None, :, 3])
        & (pb[None, :, 1] < pa[:, None, 3])
    )
    return sum(a[int(i)].overlap_area(b[int(j)]) for i, j in zip(*np.nonzero(meet), strict=True))


def _held(pieces: Sequence[ConvexPolygon], area: float, region: Sequence[ConvexPolygon]) -> float:
    """Area (m^2) of those of ``pieces`` (total ``area``) whose centroid lies inside
    ``region``."""
    c = np.array([p.centroid for p in pieces])
    held = np.zeros(len(pieces), dtype=bool)
    for q in region:
        held |= np.all(c @ q.A.T <= q.b + 1e-9, axis=1)
    if held.all():
        return area
    return sum(p.area for p, h in zip(pieces, held, strict=True) if h)


@dataclass(frozen=True)
class _Merge:
    """Tracks whose obstacles were one detected region (``pieces``, its box ``box``)."""

    members: frozenset[int]
    pieces: tuple[ConvexPolygon, ...]
    box: FloatArray


class ObstacleTracker:
    """Tracks obstacles across frames (see the module docstring for every rule).

    Parameters (m, s, m/s): ``match_distance`` the largest centroid jump a detection may make
    from its track's prediction; ``forget_after`` (frames) and ``miss_timeout`` (s) the miss
    limits; ``confirm`` of ``window`` updates for a birth; ``accel_noise`` (m/s^2/sqrt(Hz)) the
    process noise; ``measurement_sigma`` (m) the noise of a freshly measured centroid; ``max_speed`` (m/s) the prior spread of a new track's velocity;
    ``gate_chi2`` the association gate; ``area_change`` the relative area change that makes an
    outline deformed, ``reshape_after`` (s) how long until a changed shape is accepted;
    ``moving_chi2``, ``static_chi2``, ``min_speed``, ``moving_hold``, ``static_hold`` the
    moving / static decision; ``frame_period`` (s) the time step of an update without a stamp;
    ``merge_overlap`` (0..1) the overlap fraction by which a track claims a detection (a
    merge) and a detection continues a merged region; ``split_area_ratio`` (> 1) the largest
    area ratio between a member of a split region and the detection it is given.

    Raises:
        VisionError: a parameter out of range (the message names it).
    """

    def __init__(
        self,
        match_distance: float = 0.15,
        forget_after: int = 5,
        confirm: int = 2,
        window: int = 3,
        miss_timeout: float = 0.0,
        accel_noise: float = 0.01,
        measurement_sigma: float = 0.001,
        max_speed: float = 0.5,
        gate_chi2: float = 16.0,
        area_change: float = 0.25,
        reshape_after: float = 1.0,
        moving_chi2: float = 13.8,
        static_chi2: float = 6.0,
        min_speed: float = 0.01,
        moving_hold: float = 0.2,
        static_hold: float = 1.0,
        frame_period: float = 1.0 / 30.0,
        merge_overlap: float = 0.25,
        split_area_ratio: float = 3.0,
    ) -> None:
        if not (math.isfinite(match_distance) and match_distance > 0) or forget_after < 0:
            raise VisionError("match_distance must be > 0 and forget_after >= 0")
        if not 1 <= confirm <= window:
            raise VisionError(f"need 1 <= confirm <= window, got {confirm} and {window}")
        positive = {
            "accel_noise": accel_noise,
            "measurement_sigma": measurement_sigma,
            "max_speed": max_speed,
            "gate_chi2": gate_chi2,
            "area_change": area_change,
            "moving_chi2": moving_chi2,
            "static_chi2": static_chi2,
            "frame_period": frame_period,
        }
        for name, val in positive.items():
            if not (math.isfinite(val) and val > 0):
                raise VisionError(f"{name} must be finite and > 0, got {val}")
        for name, val in (
            ("miss_timeout", miss_timeout),
            ("reshape_after", reshape_after),
            ("min_speed", min_speed),
            ("moving_hold", moving_hold),
            ("static_hold", static_hold),
        ):
            if not (math.isfinite(val) and val >= 0):
                raise VisionError(f"{name} must be finite and >= 0, got {val}")
        if not (math.isfinite(merge_overlap) and 0.0 < merge_overlap <= 1.0):
            raise VisionError(f"merge_overlap must be in (0, 1], got {merge_overlap}")
        if not (math.isfinite(split_area_ratio) and split_area_ratio > 1.0):
            raise VisionError(f"split_area_ratio must be finite and > 1, got {split_area_ratio}")
        if static_chi2 > moving_chi2:
            raise VisionError(
                f"static_chi2 ({static_chi2}) must not exceed moving_chi2 ({moving_chi2})"
            )
        self.match_distance = float(match_distance)
        self.forget_after = int(forget_after)
        self.confirm = int(confirm)
        self.window = int(window)
        self.miss_timeout = float(miss_timeout)
        self.q = float(accel_noise) ** 2
        self.r_fresh = float(measurement_sigma) ** 2
        self.max_speed = float(max_speed)
        self.gate_chi2 = float(gate_chi2)
        self.area_change = float(area_change)
        self.reshape_after = float(reshape_after)
        self.moving_chi2 = float(moving_chi2)
        self.static_chi2 = float(static_chi2)
        self.min_speed = float(min_speed)
        self.moving_hold = float(moving_hold)
        self.static_hold = float(static_hold)
        self.frame_period = float(frame_period)
        self.merge_overlap = float(merge_overlap)
        self.log_split_ratio = math.log(float(split_area_ratio))
        self._tracks: dict[int, _State] = {}
        self._merges: list[_Merge] = []
        self._next = 0
        self._stamp: float | None = None
        self._memo: dict[
            tuple[int, ...], tuple[tuple[ConvexPolygon, ...], tuple[FloatArray, float]]
        ] = {}
        #: Updates applied (frames whose stamp moved forward).
        self.updates = 0
        #: Frames ignored: stamp older than or equal to the last one.
        self.dropped = 0

    @property
    def primed(self) -> bool:
        """Whether enough frames were seen for an obstacle to be confirmed."""
        return self.updates >= self.confirm

    @property
    def stamp(self) -> float | None:
        """The stamp (s) of the last applied update (``None``: none yet)."""
        return self._stamp

    # ----- the filter ---------------------------------------------------------------------
    def _predict(self, s: _State, dt: float) -> None:
        if dt <= 0.0:
            return
        q = self.q
        s.x[0] += dt * s.x[2]
        s.x[1] += dt * s.x[3]
        pp, pv, vv = s.pp, s.pv, s.vv
        s.pp = pp + 2.0 * dt * pv + dt * dt * vv + q * dt**3 / 3.0
        s.pv = pv + dt * vv + q * dt * dt / 2.0
        s.vv = vv + q * dt

    def _innovation(self, s: _State, z: FloatArray, r: float) -> tuple[float, float, float]:
        """(y_x, y_y, squared Mahalanobis distance) of measurement ``z`` against ``s``."""
        yx, yy = float(z[0]) - s.x[0], float(z[1]) - s.x[1]
        return yx, yy, (yx * yx + yy * yy) / (s.pp + r)

    def _correct(self, s: _State, z: FloatArray, r: float, fresh: bool) -> None:
        yx, yy, d2 = self._innovation(s, z, r)
        if fresh and d2 > self.gate_chi2:
            # A manoeuvre (a patrol's corner) or a jump: widen the prior in proportion, so
            # the filter follows instead of trusting its old velocity.
            f = d2 / self.gate_chi2
            s.pp, s.pv, s.vv = s.pp * f, s.pv * f, s.vv * f
        sden = s.pp + r
        kp, kv = s.pp / sden, s.pv / sden
        s.x[0] += kp * yx
        s.x[1] += kp * yy
        s.x[2] += kv * yx
        s.x[3] += kv * yy
        pp, pv, vv = s.pp, s.pv, s.vv
        s.pp, s.pv, s.vv = (1.0 - kp) * pp, (1.0 - kp) * pv, vv - kv * pv
        s.vv = max(s.vv, 1e-18)
        s.pp = max(s.pp, 1e-18)

    def _classify(self, s: _State, stamp: float) -> float:
        """Update ``s.moving`` with hysteresis; returns the velocity's chi^2 from zero."""
        speed2 = s.x[2] ** 2 + s.x[3] ** 2
        chi2 = speed2 / max(s.vv, 1e-18)
        speed = math.sqrt(speed2)
        if s.moving:
            flip = chi2 < self.static_chi2 or speed < 0.5 * self.min_speed
            hold = self.static_hold
        else:
            flip = chi2 > self.moving_chi2 and speed >= self.min_speed
            hold = self.moving_hold
        if not flip:
            s.flip_since = None
        else:
            if s.flip_since is None:
                s.flip_since = stamp
            if stamp - s.flip_since >= hold:
                s.moving = not s.moving
                s.flip_since = None
        return chi2

    # ----- one frame ----------------------------------------------------------------------
    def update(
        self,
        polygons: Sequence[ConvexPolygon],
        groups: Sequence[int] = (),
        stamp: float | None = None,
    ) -> list[TrackedObstacle]:
        """Match this frame's ``polygons`` (``groups[k]``: the obstacle polygon k is a piece
        of; empty: one polygon per obstacle), taken at ``stamp`` (s); return the confirmed
        obstacles' pieces sorted by id (see :meth:`tracks` for the estimates).

        Raises:
            VisionError: ``groups`` not one per polygon, or a non-finite ``stamp``.
        """
        if groups and len(groups) != len(polygons):
            raise VisionError(f"{len(groups)} groups for {len(polygons)} polygons")
        if stamp is None:
            stamp = (self._stamp if self._stamp is not None else 0.0) + (
                self.frame_period if self._stamp is not None else 0.0
            )
        elif not math.isfinite(stamp):
            raise VisionError(f"stamp must be finite, got {stamp}")
        if self._stamp is not None and stamp <= self._stamp:
            self.dropped += 1
            return self.confirmed()
        dt = 0.0 if self._stamp is None else stamp - self._stamp
        self._stamp = float(stamp)
        self.updates += 1
        found = _group(polygons, groups)
        # (centroid, area) per obstacle; a reused outline (the same polygon objects as last
        # frame) takes last frame's values: a polygon's area is not cached and costs ~0.1 ms.
        memo = self._memo
        self._memo = {}
        measured = []
        for ps in found:
            key = tuple(id(p) for p in ps)
            hit = memo.get(key)
            got = hit[1] if hit is not None and all(
                a is b for a, b in zip(hit[0], ps, strict=True)) else _centroid_area(ps)  # fmt: skip
            self._memo[key] = (ps, got)
            measured.append(got)
        tracks = list(self._tracks.values())
        for s in tracks:
            self._predict(s, dt)
            s.measured = False
            s.merged = False
        box_of: dict[int, FloatArray] = {}

        def boxes(j: int) -> FloatArray:
            if j not in box_of:
                box_of[j] = _box(found[j])
            return box_of[j]

        split, merged_d = self._merges_and_splits(tracks, found, measured, boxes)
        taken_t = {i for i, _ in split} | {i for i, s in enumerate(tracks) if s.merged}
        taken_d = {j for _, j in split} | merged_d
        # The assignment of the rest: gated Mahalanobis costs, least total.
        cost = np.full((len(tracks), len(found)), _NO_PAIR)
        near = self.match_distance
        for i, s in enumerate(tracks):
            if i in taken_t:
                continue
            px, py = s.x[0], s.x[1]
            for j, (z, _) in enumerate(measured):
                if j in taken_d:
                    continue
                if abs(float(z[0]) - px) > near or abs(float(z[1]) - py) > near:
                    continue
                r = self._noise(s, self._reused(s, found[j]), stamp)
                yx, yy, d2 = self._innovation(s, z, r)
                if math.hypot(yx, yy) > near:
                    continue
                if d2 <= self.gate_chi2 or _inside((s.x[0], s.x[1]), found[j]):
                    cost[i, j] = min(d2, _NO_PAIR / 10)
        pairs: list[tuple[int, int]] = []
        if tracks and found:
            rows, cols = linear_sum_assignment(cost)
            pairs = [(int(i), int(j)) for i, j in zip(rows, cols, strict=True)
                     if cost[i, j] < _NO_PAIR]  # fmt: skip
        full = (1 << self.window) - 1
        split += self._second_chance(tracks, found, measured, boxes, pairs, split, taken_t, taken_d)
        for i, j in split:
            self._restart_outside_gate(tracks[i], measured[j][0], found[j], stamp)
        pairs += split
        used_t = {i for i, _ in pairs} | taken_t
        used_d = {j for _, j in pairs} | taken_d
        for s in tracks:
            if s.merged:
                s.hits = ((s.hits << 1) | 1) & full
                s.missed = 0
                s.last_seen = stamp
        for i, j in pairs:
            deformed = abs(measured[j][1] / tracks[i].area - 1.0) > self.area_change
            merged = deformed and any(
                k != i and t.confirmed and _inside((t.x[0], t.x[1]), found[j])
                for k, t in enumerate(tracks)
            )
            self._hit(tracks[i], found[j], measured[j], stamp, full, merged)
        for i, s in enumerate(tracks):
            if i in used_t:
                continue
            s.hits = (s.hits << 1) & full
            covered = any(_inside((s.x[0], s.x[1]), ps) for ps in found)
            if covered and s.confirmed:
                s.last_seen = stamp  # merged with another obstacle in the image: still there
                s.missed = 0
                continue
            s.missed += 1
            gone = s.missed > self.forget_after and stamp - s.last_seen > self.miss_timeout
            if gone or (not s.confirmed and s.hits == 0):
                del self._tracks[s.id]
        for j, ps in enumerate(found):
            if j not in used_d:
                z, area = measured[j]
                s = _State(self._next, ps, z, area, stamp, self.r_fresh, self.max_speed**2,
                           self.confirm <= 1)  # fmt: skip
                self._tracks[self._next] = s
                self._next += 1
        for s in self._tracks.values():
            if not s.merged:  # a merged region is no evidence of either member's motion
                self._classify(s, stamp)
        return self.confirmed()

    # ----- merges and splits --------------------------------------------------------------
    def _predicted_outline(self, s: _State) -> tuple[tuple[ConvexPolygon, ...], FloatArray]:
        """The outline ``s`` is expected at, after the prediction: a static track's last
        outline as measured, a moving one's moved to the predicted centroid; its boxes."""
        if s.moving:
            dx, dy = s.x[0] - s.pieces_at[0], s.x[1] - s.pieces_at[1]
            pieces = tuple(p.translated(dx, dy) for p in s.pieces)
            return pieces, _box(pieces)
        return s.pieces, _box(s.pieces)

    def split_cost(
        self,
        predicted: Sequence[ConvexPolygon],
        area: float,
        centre: Sequence[float],
        moving: bool,
        pieces: Sequence[ConvexPolygon],
        measured: tuple[FloatArray, float],
        boxes: tuple[FloatArray, FloatArray] | None = None,
    ) -> float:
        """The cost (dimensionless, >= 0) of giving a detection (``pieces``, its centroid and
        area ``measured``) split from a merged region to a track predicted at outline
        ``predicted`` (area ``area``, m^2; centroid ``centre``, m): |log| of the area ratio,
        half the |log| ratios of the boxes' width and height, 1 - IoU of the outlines (twice
        for a static track, whose outline is its measured one), and the centroid distance in
        units of ``match_distance`` (at most 3). ``inf``: the areas differ by more than
        ``split_area_ratio``. ``boxes``: the two outlines' piece boxes, if known."""
        z, d_area = measured
        a_term = abs(math.log(max(d_area, 1e-12) / max(area, 1e-12)))
        if a_term > self.log_split_ratio:
            return math.inf
        pbox, dbox = boxes if boxes is not None else (_box(predicted), _box(pieces))
        ext = sum(
            abs(math.log(max(wd, 1e-3) / max(wp, 1e-3)))
            for wp, wd in zip(_extent(pbox), _extent(dbox), strict=True)
        )
        inter = _overlap(predicted, pieces, pbox, dbox)
        iou = inter / max(area + d_area - inter, 1e-12)
        dist = math.dist((float(z[0]), float(z[1])), centre) / self.match_distance
        return a_term + 0.5 * ext + (1.0 if moving else 2.0) * (1.0 - iou) + min(dist, 3.0)

    def _merges_and_splits(
        self,
        tracks: list[_State],
        found: list[tuple[ConvexPolygon, ...]],
        measured: list[tuple[FloatArray, float]],
        boxes: Callable[[int], FloatArray],
    ) -> tuple[list[tuple[int, int]], set[int]]:
        """Continue, split or begin merged regions. Returns the (track, detection) pairs of
        split regions (to be updated as matches) and the detections that are merged regions;
        sets ``merged`` on every member of a merged region (neither updated nor missed)."""
        index = {s.id: i for i, s in enumerate(tracks)}
        outlines: dict[int, tuple[tuple[ConvexPolygon, ...], FloatArray]] = {}

        def predicted(i: int) -> tuple[tuple[ConvexPolygon, ...], FloatArray]:
            if i not in outlines:
                outlines[i] = self._predicted_outline(tracks[i])
            return outlines[i]

        frac = self.merge_overlap
        split: list[tuple[int, int]] = []
        done_t: set[int] = set()
        done_d: set[int] = set()
        carried: dict[int, set[int]] = {}  # detection -> members of a merge it continues
        for m in self._merges:
            members = [index[t] for t in m.members if t in index]
            dets = [
                j
                for j, ps in enumerate(found)
                if not _apart(boxes(j), m.box)
                and _held(ps, measured[j][1], m.pieces) >= frac * measured[j][1]
            ]
            if len(dets) == 1:
                carried.setdefault(dets[0], set()).update(members)
            elif len(dets) >= 2:
                pairs = self._assign_split(tracks, members, dets, found, measured, boxes, predicted)
                split += pairs
                done_t.update(i for i, _ in pairs)
                done_d.update(j for _, j in pairs)
        # Claims: each confirmed track the detection holding its predicted centroid, or else
        # the one holding most of its predicted outline (at least ``frac`` of it).
        claims: dict[int, set[int]] = {j: set(v) - done_t for j, v in carried.items()}
        in_carried = set().union(*carried.values()) if carried else set()
        free = [j for j in range(len(found)) if j not in done_d]
        for i, s in enumerate(tracks):
            if not s.confirmed or i in done_t or i in in_carried:
                continue
            at = (s.x[0], s.x[1])
            order = sorted(free, key=lambda j: math.dist(at, measured[j][0]))
            best = next((j for j in order if _inside(at, found[j])), -1)
            if best < 0:
                ps, box = predicted(i)
                best_f = frac
                for j in order:
                    f = _overlap(ps, found[j], box, boxes(j)) / max(s.area, 1e-12)
                    if f >= best_f:
                        best, best_f = j, f
            if best >= 0:
                claims.setdefault(best, set()).add(i)
        self._merges = []
        merged_d: set[int] = set()
        for j, group in claims.items():
            if j in done_d or len(group) < 2:
                continue
            merged_d.add(j)
            for i in group:
                tracks[i].merged = True
            self._merges.append(_Merge(frozenset(tracks[i].id for i in group), found[j], boxes(j)))
        return split, merged_d

    def _assign_split(
        self,
        tracks: list[_State],
        members: list[int],
        dets: list[int],
        found: list[tuple[ConvexPolygon, ...]],
        measured: list[tuple[FloatArray, float]],
        boxes: Callable[[int], FloatArray],
        predicted: Callable[[int], tuple[tuple[ConvexPolygon, ...], FloatArray]],
    ) -> list[tuple[int, int]]:
        """Members of a region that split into the detections ``dets``: the pairs of least
        total :meth:`split_cost` (pairs whose areas differ too much are never made)."""
        members = [i for i in members if tracks[i].confirmed]
        if not members:
            return []
        cost = np.full((len(members), len(dets)), _NO_PAIR)
        for a, i in enumerate(members):
            s = tracks[i]
            ps, box = predicted(i)
            for b, j in enumerate(dets):
                c = self.split_cost(ps, s.area, (s.x[0], s.x[1]), s.moving, found[j], measured[j],
                                    (box, boxes(j)))  # fmt: skip
                if math.isfinite(c):
                    cost[a, b] = c
        rows, cols = linear_sum_assignment(cost)
        return [(members[int(a)], dets[int(b)]) for a, b in zip(rows, cols, strict=True)
                if cost[a, b] < _NO_PAIR]  # fmt: skip

    def _second_chance(
        self,
        tracks: list[_State],
        found: list[tuple[ConvexPolygon, ...]],
        measured: list[tuple[FloatArray, float]],
        boxes: Callable[[int], FloatArray],
        pairs: list[tuple[int, int]],
        split: list[tuple[int, int]],
        taken_t: set[int],
        taken_d: set[int],
    ) -> list[tuple[int, int]]:
        """Confirmed tracks and detections left unpaired by the gated assignment, paired by
        least total :meth:`split_cost` where the detection overlaps the track's predicted
        outline, its centroid lies within ``match_distance`` of the prediction and the areas
        agree within ``area_change`` (a track whose prediction ran off its obstacle, e.g. on
        reused outlines through a turn, is not replaced by a new id)."""
        used_t = {i for i, _ in pairs} | {i for i, _ in split} | taken_t
        used_d = {j for _, j in pairs} | {j for _, j in split} | taken_d
        left_t = [i for i, s in enumerate(tracks) if s.confirmed and i not in used_t]
        left_d = [j for j in range(len(found)) if j not in used_d]
        if not left_t or not left_d:
            return []
        cost = np.full((len(left_t), len(left_d)), _NO_PAIR)
        same = math.log1p(self.area_change)
        for a, i in enumerate(left_t):
            s = tracks[i]
            ps, box = self._predicted_outline(s)
            for b, j in enumerate(left_d):
                z, area = measured[j]
                if math.dist((float(z[0]), float(z[1])), (s.x[0], s.x[1])) > self.match_distance:
                    continue
                if abs(math.log(max(area, 1e-12) / max(s.area, 1e-12))) > same:
                    continue
                if _overlap(ps, found[j], box, boxes(j)) <= 0.0:
                    continue
                cost[a, b] = self.split_cost(ps, s.area, (s.x[0], s.x[1]), s.moving, found[j],
                                             measured[j], (box, boxes(j)))  # fmt: skip
        rows, cols = linear_sum_assignment(cost)
        return [(left_t[int(a)], left_d[int(b)]) for a, b in zip(rows, cols, strict=True)
                if cost[a, b] < _NO_PAIR]  # fmt: skip

    def _restart_outside_gate(
        self, s: _State, z: FloatArray, pieces: tuple[ConvexPolygon, ...], stamp: float
    ) -> None:
        """A track given a detection on a split whose centroid ``z`` lies outside its
        filter's gate (it was predicted, unmeasured, through a merge or a turn): its position
        restarts at ``z`` and its velocity's variance at least at the prior ``max_speed``^2
        (the mean kept), so the jump is not taken as a velocity and the next measurements
        teach the filter its velocity as they would a new track's."""
        r = self._noise(s, self._reused(s, pieces), stamp)
        if self._innovation(s, z, r)[2] > self.gate_chi2:
            s.x[0], s.x[1] = float(z[0]), float(z[1])
            s.pp, s.pv = self.r_fresh, 0.0
            s.vv = max(s.vv, self.max_speed**2)

    def _noise(self, s: _State, reused: bool, stamp: float) -> float:
        """The centroid's noise variance (m^2 per axis): ``measurement_sigma``^2 for a fresh
        outline; for a reused one (measured at ``s.fresh_at``) that plus how far the track may
        have moved since, (|v|^2 + var v) dt^2."""
        if not reused:
            return self.r_fresh
        dt = stamp - s.fresh_at
        drift = (s.x[2] ** 2 + s.x[3] ** 2 + s.vv) * dt * dt
        return self.r_fresh + drift

    def _reused(self, s: _State, pieces: tuple[ConvexPolygon, ...]) -> bool:
        """Whether ``pieces`` are the very polygons ``s`` already holds (the detector reused
        its outline: the dark mask did not change)."""
        return len(pieces) == len(s.pieces) and all(
            a is b for a, b in zip(pieces, s.pieces, strict=True)
        )

    def _hit(
        self,
        s: _State,
        pieces: tuple[ConvexPolygon, ...],
        measured: tuple[FloatArray, float],
        stamp: float,
        full: int,
        merged: bool,
    ) -> None:
        """``s`` matched ``pieces``; ``merged``: they also cover another track's prediction
        (two obstacles one region in the image: never taken as the track's new shape)."""
        z, area = measured
        s.hits = ((s.hits << 1) | 1) & full
        s.confirmed = s.confirmed or s.hits.bit_count() >= self.confirm
        s.missed = 0
        s.last_seen = stamp
        if abs(area / s.area - 1.0) > self.area_change:
            if s.deformed_since is None:
                s.deformed_since = stamp
            if merged or stamp - s.deformed_since < self.reshape_after:
                return  # keep the filter and the last good outline
            # The new shape stands: it is the outline now; restart the position there.
            s.x[0], s.x[1] = float(z[0]), float(z[1])
            s.pp, s.pv = self.r_fresh, 0.0
        else:
            reused = self._reused(s, pieces)
            self._correct(s, z, self._noise(s, reused, stamp), not reused)
            if not reused:
                s.fresh_at = stamp
        s.deformed_since = None
        s.pieces = pieces
        s.pieces_at = (float(z[0]), float(z[1]))
        s.area = area
        s.measured = True

    # ----- output -------------------------------------------------------------------------
    def _outline(self, s: _State) -> tuple[ConvexPolygon, ...]:
        if not s.moving or s.measured:
            return s.pieces
        dx, dy = s.x[0] - s.pieces_at[0], s.x[1] - s.pieces_at[1]
        return tuple(p.translated(dx, dy) for p in s.pieces)

    def confirmed(self) -> list[TrackedObstacle]:
        """The confirmed obstacles' pieces (as :meth:`update` returned), sorted by id."""
        return [
            TrackedObstacle(tid, p)
            for tid, s in sorted(self._tracks.items())
            if s.confirmed
            for p in self._outline(s)
        ]

    def tracks(self) -> list[Track]:
        """The confirmed tracks at the last update's stamp, sorted by id."""
        out: list[Track] = []
        stamp = self._stamp if self._stamp is not None else 0.0
        for tid, s in sorted(self._tracks.items()):
            if not s.confirmed:
                continue
            vv, pp = s.vv, s.pp
            speed2 = s.x[2] ** 2 + s.x[3] ** 2
            out.append(
                Track(
                    id=tid,
                    pieces=self._outline(s),
                    position=(s.x[0], s.x[1]),
                    velocity=(s.x[2], s.x[3]),
                    position_cov=(pp, 0.0, 0.0, pp),
                    velocity_cov=(vv, 0.0, 0.0, vv),
                    moving=s.moving,
                    speed_chi2=speed2 / max(vv, 1e-18),
                    stamp=stamp,
                    age=stamp - s.born,
                    measured=s.measured,
                )
            )
        return out
