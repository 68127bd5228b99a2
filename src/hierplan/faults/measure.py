"""What a fault did to the robot, measured on its ground-truth track.

Times are seconds on one clock (the track's stamps; the caller puts the fault's moments on
that clock), lengths metres, speeds m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from hierplan.world import World

__all__ = ["REST_HOLD", "REST_SPEED", "FaultMeasures", "field_clearance", "measure_fault",
           "point_speed"]  # fmt: skip

#: The robot is at rest while no point of its wheels moves faster than this, m/s.
REST_SPEED = 0.005

#: A rest counts once it has lasted this long (or until the track ends), s.
REST_HOLD = 1.0


@dataclass(frozen=True)
class FaultMeasures:
    """The figures of one fault run (``None``: did not happen).

    ``stop_time``: from the fault to the start of the first rest after it (s; ``None``: the
    robot never stopped short of the goal). ``distance_after``: path length from the fault to that rest (m), or
    to the end of the track when it never stopped. ``recovery_time``: from the end of the fault
    to the first motion after that rest (s; 0 when it never stopped, ``None`` when it stopped
    and never moved again). ``min_clearance``: least distance of the robot disc from any
    obstacle or the field's edge from the fault on (m; <= 0 is contact). ``final_xy``: the last
    ground-truth position (m).
    """

    stop_time: float | None
    distance_after: float
    recovery_time: float | None
    min_clearance: float | None
    final_xy: tuple[float, float] | None


def point_speed(track: ArrayLike, half_track: float) -> np.ndarray:
    """Per interval of ``track`` (n x 4: t s, x m, y m, theta rad; sorted by t), the speed of
    its fastest wheel: |linear speed| + |yaw rate| * ``half_track`` (m/s), n - 1 values, each
    belonging to the interval's end. Intervals of zero duration get speed 0."""
    a = np.asarray(track, dtype=np.float64).reshape(-1, 4)
    if len(a) < 2:
        return np.zeros(0)
    dt = np.diff(a[:, 0])
    ds = np.hypot(np.diff(a[:, 1]), np.diff(a[:, 2]))
    dth = np.abs(np.angle(np.exp(1j * np.diff(a[:, 3]))))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        v = np.where(dt > 0, (ds + dth * half_track) / np.where(dt > 0, dt, 1.0), 0.0)
    return np.asarray(v, dtype=np.float64)


def field_clearance(world: World, xy: ArrayLike) -> np.ndarray:
    """Per point (n x 2, m): distance of the robot disc centred there from the nearest obstacle
    or field edge (m; negative = overlap)."""
    pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    best = np.minimum.reduce(
        [pts[:, 0], world.width - pts[:, 0], pts[:, 1], world.height - pts[:, 1]]
    )
    for poly in world.obstacles:
        best = np.minimum(best, -poly.margins(pts))
    return np.asarray(best - world.robot.radius, dtype=np.float64)


def measure_fault(
    track: ArrayLike,
    world: World,
    t_fault: float,
    t_end: float | None = None,
    rest_speed: float = REST_SPEED,
    rest_hold: float = REST_HOLD,
    goal_tolerance: float | None = None,
) -> FaultMeasures:
    """The :class:`FaultMeasures` of a fault at ``t_fault`` (s) that ended at ``t_end`` (s;
    ``None``: it never ended, then recovery is counted from ``t_fault``) on ``track`` (n x 4:
    t, x, y, theta, sorted by t; m, rad). A rest is a run of intervals all slower than
    ``rest_speed`` (m/s) lasting ``rest_hold`` s or reaching the track's end. With
    ``goal_tolerance`` (m), a rest that begins that close to the world's goal is the run's end,
    not a stop."""
    a = np.asarray(track, dtype=np.float64).reshape(-1, 4)
    after = a[a[:, 0] >= t_fault]
    if len(after) == 0:
        return FaultMeasures(None, 0.0, None, None, None)
    speed = point_speed(after, 0.5 * world.robot.wheel_separation)
    speed[~np.isfinite(speed)] = np.inf  # an interval that cannot be measured is not a rest
    t = after[:, 0]
    rest_start: int | None = None  # index into after
    i = 0
    while i < len(speed):
        if speed[i] >= rest_speed:
            i += 1
            continue
        j = i
        while j < len(speed) and speed[j] < rest_speed:
            j += 1
        # Intervals i..j-1 are slow: rest from sample i (the interval's start) to sample j.
        if j == len(speed) or t[j] - t[i] >= rest_hold:
            at_goal = goal_tolerance is not None and (
                math.hypot(after[i, 1] - world.goal[0], after[i, 2] - world.goal[1])
                <= goal_tolerance
            )
            if not at_goal:
                rest_start = i
            break
        i = j
    steps = np.hypot(np.diff(after[:, 1]), np.diff(after[:, 2]))
    clear = field_clearance(world, after[:, 1:3])
    final = (float(after[-1, 1]), float(after[-1, 2]))
    if rest_start is None:
        return FaultMeasures(None, float(steps.sum()), 0.0, float(clear.min()), final)
    stop = float(t[rest_start] - t_fault)
    dist = float(steps[:rest_start].sum())
    moving = np.nonzero(speed[rest_start:] >= rest_speed)[0]
    recovery: float | None = None
    if len(moving):
        t_move = float(t[rest_start + int(moving[0])])
        since = t_fault if t_end is None else t_end
        recovery = max(0.0, t_move - since)
    return FaultMeasures(stop, dist, recovery, float(clear.min()), final)
