"""Moving obstacles: where an obstacle of a world is at a given time (SI units, frame ``map``).

A motion moves an obstacle's outline rigidly, by translation only (it never turns). Its time
``tau`` (s) counts from the moment the obstacle appears (:attr:`ObstacleMotion.appear_at`, s of
world time; 0 unless the world file says otherwise): the outline as written in the world file
is where the obstacle is when it appears, and :meth:`offset` is the translation (m) ``tau``
seconds later, ``(0, 0)`` at ``tau = 0``. Every position is a closed-form function of time, so
any consumer (physics, camera, simulator) evaluates the same field at the same instant.

- :class:`ConstantVelocity`: ``velocity`` (m/s), reflected off the field's edges: along each
  axis the outline's bounding box bounces elastically off the edge (speed kept), so it never
  leaves the field.
- :class:`Patrol`: the point of the outline at ``path[0]`` follows the closed polyline
  ``path[0] -> ... -> path[-1] -> path[0]`` at ``speed`` (m/s), round and round.
- :class:`TimedWaypoints`: the point of the outline at the first waypoint's position is at
  ``(x_k, y_k)`` at ``tau = t_k``, linear in between, holding the first position before
  ``t_0`` and the last one after the last time.

Obstacles do not touch one another: a moving obstacle passes through any other.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "ConstantVelocity",
    "Motion",
    "ObstacleMotion",
    "Patrol",
    "TimedWaypoints",
]

Vec = tuple[float, float]


def _fold(u: float, lo: float, hi: float) -> float:
    """``u`` reflected into ``[lo, hi]`` (lo <= 0 <= hi, either may be infinite: no wall
    there): a point bouncing between two walls."""
    span = hi - lo
    if span <= 0.0:
        return 0.0
    if math.isinf(span):  # at most one wall: one reflection
        if u > hi:
            return 2.0 * hi - u
        if u < lo:
            return 2.0 * lo - u
        return u
    s = (u - lo) % (2.0 * span)
    return lo + (s if s <= span else 2.0 * span - s)


@dataclass(frozen=True)
class ConstantVelocity:
    """Constant ``velocity`` (m/s), bouncing off the field's edges.

    ``low`` and ``high`` (m, per axis, ``low <= 0 <= high``) bound the offset: how far the
    outline's bounding box can move toward the lower and upper field edges from where it
    appears (see :meth:`for_field`).
    """

    velocity: Vec
    low: Vec = (-math.inf, -math.inf)
    high: Vec = (math.inf, math.inf)

    @classmethod
    def for_field(
        cls, velocity: Vec, bbox: tuple[float, float, float, float], field_size: Vec
    ) -> ConstantVelocity:
        """The motion of an outline with bounding box ``bbox`` (x0, y0, x1, y1; m) that lies in
        the field ``[0, w] x [0, h]`` (``field_size``, m)."""
        x0, y0, x1, y1 = bbox
        w, h = field_size
        return cls(velocity, (min(0.0, -x0), min(0.0, -y0)), (max(0.0, w - x1), max(0.0, h - y1)))

    def offset(self, tau: float) -> Vec:
        """Translation (m) ``tau`` s (>= 0) after the obstacle appeared."""
        vx, vy = self.velocity
        return (
            _fold(vx * tau, self.low[0], self.high[0]),
            _fold(vy * tau, self.low[1], self.high[1]),
        )

    def extent(self) -> tuple[Vec, Vec]:
        """The least and greatest offset (m, per axis) over all time."""
        lo = tuple(0.0 if v == 0.0 else a for v, a in zip(self.velocity, self.low, strict=True))
        hi = tuple(0.0 if v == 0.0 else b for v, b in zip(self.velocity, self.high, strict=True))
        return (lo[0], lo[1]), (hi[0], hi[1])

    def to_dict(self) -> dict[str, Any]:
        """The world-file form: ``{"velocity": [vx, vy]}``."""
        return {"velocity": list(self.velocity)}


@dataclass(frozen=True)
class Patrol:
    """Round and round the closed polyline ``path`` (m; at least 2 points, positive length)
    at ``speed`` (m/s, > 0), starting at ``path[0]``."""

    path: tuple[Vec, ...]
    speed: float
    _cum: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pts = (*self.path, self.path[0])
        cum = [0.0]
        for a, b in itertools.pairwise(pts):
            cum.append(cum[-1] + math.dist(a, b))
        object.__setattr__(self, "_cum", tuple(cum))

    @property
    def length(self) -> float:
        """Length (m) of one lap, the closing segment included."""
        return self._cum[-1]

    def position(self, tau: float) -> Vec:
        """Where the path point is ``tau`` s (>= 0) after the start (m)."""
        cum = self._cum
        s = (self.speed * tau) % cum[-1]
        k = min(max(bisect.bisect_right(cum, s) - 1, 0), len(self.path) - 1)
        a = self.path[k]
        b = self.path[(k + 1) % len(self.path)]
        seg = cum[k + 1] - cum[k]
        f = (s - cum[k]) / seg if seg > 0.0 else 0.0
        return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))

    def offset(self, tau: float) -> Vec:
        """Translation (m) ``tau`` s (>= 0) after the obstacle appeared."""
        x, y = self.position(tau)
        return (x - self.path[0][0], y - self.path[0][1])

    def extent(self) -> tuple[Vec, Vec]:
        """The least and greatest offset (m, per axis) over all time (at the path's points)."""
        x0, y0 = self.path[0]
        dx = [x - x0 for x, _ in self.path]
        dy = [y - y0 for _, y in self.path]
        return (min(dx), min(dy)), (max(dx), max(dy))

    def to_dict(self) -> dict[str, Any]:
        """The world-file form: ``{"patrol": {"path": [[x, y], ...], "speed": v}}``."""
        return {"patrol": {"path": [list(p) for p in self.path], "speed": self.speed}}


@dataclass(frozen=True)
class TimedWaypoints:
    """``points`` (t, x, y) (s, m, m; at least 2, times >= 0 and strictly increasing): linear
    between them, the first position held before the first time, the last after the last."""

    points: tuple[tuple[float, float, float], ...]

    def position(self, tau: float) -> Vec:
        """Where the waypoint path is at ``tau`` s (m)."""
        pts = self.points
        if tau <= pts[0][0]:
            return (pts[0][1], pts[0][2])
        if tau >= pts[-1][0]:
            return (pts[-1][1], pts[-1][2])
        k = bisect.bisect_right([p[0] for p in pts], tau) - 1
        (t0, x0, y0), (t1, x1, y1) = pts[k], pts[k + 1]
        f = (tau - t0) / (t1 - t0)
        return (x0 + f * (x1 - x0), y0 + f * (y1 - y0))

    def offset(self, tau: float) -> Vec:
        """Translation (m) ``tau`` s (>= 0) after the obstacle appeared."""
        x, y = self.position(tau)
        return (x - self.points[0][1], y - self.points[0][2])

    def extent(self) -> tuple[Vec, Vec]:
        """The least and greatest offset (m, per axis) over all time (at the waypoints)."""
        _, x0, y0 = self.points[0]
        dx = [x - x0 for _, x, _ in self.points]
        dy = [y - y0 for _, _, y in self.points]
        return (min(dx), min(dy)), (max(dx), max(dy))

    def to_dict(self) -> dict[str, Any]:
        """The world-file form: ``{"waypoints": [[t, x, y], ...]}``."""
        return {"waypoints": [list(p) for p in self.points]}


#: One of the motion kinds.
Motion = ConstantVelocity | Patrol | TimedWaypoints


@dataclass(frozen=True)
class ObstacleMotion:
    """When and where one obstacle is: absent before ``appear_at`` (s of world time, >= 0),
    then its outline as written translated by ``motion.offset(t - appear_at)`` (``motion``
    None: it stands where written)."""

    motion: Motion | None = None
    appear_at: float = 0.0

    @property
    def static(self) -> bool:
        """Whether the obstacle is there from t = 0 and never moves."""
        return self.motion is None and self.appear_at <= 0.0

    def present(self, t: float) -> bool:
        """Whether the obstacle is in the field at world time ``t`` (s)."""
        return t >= self.appear_at

    def offset(self, t: float) -> Vec:
        """Translation (m) of the outline at world time ``t`` (s; before it appears: where it
        will appear)."""
        if self.motion is None:
            return (0.0, 0.0)
        return self.motion.offset(max(t - self.appear_at, 0.0))
