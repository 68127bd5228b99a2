"""Initial guesses for the OCP: a kinematically plausible rollout, or the previous plan shifted."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from hierplan.kinematics import Pose2D, step
from hierplan.trajectory.bspline import SplineBasis, SplineTrajectory
from hierplan.world import Robot

__all__ = ["rollout_guess", "shifted_guess"]

FloatArray = NDArray[np.float64]


def rollout_guess(
    basis: SplineBasis,
    robot: Robot,
    pose: tuple[float, float, float],
    route: Sequence[Sequence[float]],
    speed_fraction: float = 0.5,
    samples: int = 80,
) -> FloatArray:
    """Control points (n x 2) fitted to a rollout of Eqs. 6-8 that steers along ``route``.

    The rollout drives at ``speed_fraction * u_max`` and turns at most as sharply as the wheel
    limits allow, so from any heading (also facing away from the goal) it describes the arc a
    real turn needs; points of ``route`` (m) are taken in order, the next once within 5 cm.
    """
    umax, L = robot.max_wheel_speed, robot.wheel_separation
    v = speed_fraction * umax
    wmax = min(2.0 * v / L, 2.0 * (umax - v) / L)
    dt = basis.horizon / samples
    p = Pose2D(*pose)
    pts = [(p.x, p.y)]
    goals = [np.asarray(r, dtype=np.float64) for r in route]
    k = 0
    for _ in range(samples):
        while k < len(goals) - 1 and math.hypot(goals[k][0] - p.x, goals[k][1] - p.y) < 0.05:
            k += 1
        g = goals[k] if goals else np.array([p.x + math.cos(p.theta), p.y + math.sin(p.theta)])
        err = math.remainder(math.atan2(g[1] - p.y, g[0] - p.x) - p.theta, 2 * math.pi)
        w = float(np.clip(3.0 * err, -wmax, wmax))
        p = step(p, v - 0.5 * w * L, v + 0.5 * w * L, L, dt)
        pts.append((p.x, p.y))
    t = np.linspace(0.0, basis.horizon, samples + 1)
    return basis.fit(t, np.array(pts))


def shifted_guess(traj: SplineTrajectory, basis: SplineBasis, start_time: float) -> FloatArray:
    """Control points of ``traj`` re-fitted on ``[start_time, start_time + T]``.

    Beyond the end of ``traj`` the guess continues straight at the final velocity.
    """
    t = np.linspace(0.0, basis.horizon, 4 * basis.n_control)
    ta = start_time + t
    inside = np.minimum(ta, traj.end_time)
    xy = traj.at(inside)
    vend = traj.local(traj.basis.horizon, 1)
    xy = xy + np.maximum(ta - traj.end_time, 0.0)[:, None] * vend[None, :]
    return basis.fit(t, xy)
