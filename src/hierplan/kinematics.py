"""Differential-drive (TeRK) kinematics, paper Eqs. 6-8, in SI units.

The paper writes the model with wheel *angular* rates and the wheel radius R::

    x' = R/2 (u_l + u_r) cos(theta),  y' = R/2 (u_l + u_r) sin(theta),  theta' = R/L (u_r - u_l)

hierplan commands wheel *rim* speeds v_l = R u_l and v_r = R u_r (m/s), so here::

    v = (v_l + v_r) / 2,   omega = (v_r - v_l) / L

with L the wheel separation (m). :func:`step` integrates one interval exactly (on the circular
arc the constant rim speeds describe), so long simulations do not drift with the step size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Pose2D", "body_rates", "step", "wheel_speeds"]


@dataclass(frozen=True)
class Pose2D:
    """Planar pose: position (m) and heading (rad, counter-clockwise from +x) in frame map."""

    x: float
    y: float
    theta: float


def body_rates(v_left: float, v_right: float, wheel_separation: float) -> tuple[float, float]:
    """Forward speed (m/s) and turn rate (rad/s) from the two rim speeds (m/s)."""
    return 0.5 * (v_left + v_right), (v_right - v_left) / wheel_separation


def wheel_speeds(v: float, omega: float, wheel_separation: float) -> tuple[float, float]:
    """Left and right rim speeds (m/s) for forward speed ``v`` (m/s) and turn rate ``omega`` (rad/s)."""
    half = 0.5 * omega * wheel_separation
    return v - half, v + half


def step(pose: Pose2D, v_left: float, v_right: float, wheel_separation: float, dt: float) -> Pose2D:
    """Pose after ``dt`` seconds at constant rim speeds, integrated exactly along the arc."""
    v, w = body_rates(v_left, v_right, wheel_separation)
    th = pose.theta
    if abs(w * dt) < 1e-9:
        # Straight line (second-order term keeps the tiny-turn case continuous).
        mid = th + 0.5 * w * dt
        return Pose2D(pose.x + v * dt * math.cos(mid), pose.y + v * dt * math.sin(mid), th + w * dt)
    th2 = th + w * dt
    r = v / w
    return Pose2D(
        pose.x + r * (math.sin(th2) - math.sin(th)),
        pose.y - r * (math.cos(th2) - math.cos(th)),
        math.atan2(math.sin(th2), math.cos(th2)),
    )
