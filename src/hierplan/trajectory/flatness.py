"""Differential flatness of the TeRK (paper Eqs. 6-12) with flat outputs x, y (SI units).

From the first and second time derivatives of the flat outputs::

    theta = atan2(y', x')
    v     = sqrt(x'^2 + y'^2)                      (m/s)
    omega = (x' y'' - y' x'') / v^2                (rad/s, counter-clockwise positive)
    u_r   = v + omega L / 2,   u_l = v - omega L / 2   (rim speeds, m/s)

with ``L`` the wheel separation. The paper prints the numerator of the turn term in Eqs. 11-12 as
``(x' y'' + y' x'')``: that is a misprint. The curvature of a planar curve is
``(x' y'' - y' x'') / v^3``; with the plus sign a straight line along the diagonal
(x' = y' = 1, x'' = y'' = 1) would get a non-zero turn rate. The minus sign is what integrating
Eqs. 6-8 reproduces (see ``test/core/trajectory/test_flatness.py``). The paper's "1.5" is
``L / (2 R)`` in its units of wheel angular speed; here rim speeds make it ``L / 2``.

The expressions are singular at ``v = 0``; the OCP keeps ``v >= v_min > 0`` on the horizon (see
:mod:`hierplan.trajectory.ocp`), so they are only evaluated where they are defined.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["FlatState", "flat_state", "heading", "speed", "turn_rate", "wheel_speeds"]

FloatArray = NDArray[np.float64]


def _split(d1: ArrayLike) -> tuple[FloatArray, FloatArray]:
    a = np.asarray(d1, dtype=np.float64)
    return a[..., 0], a[..., 1]


def heading(d1: ArrayLike) -> FloatArray:
    """Heading (rad) ``atan2(y', x')`` from first derivatives (..., 2)."""
    dx, dy = _split(d1)
    return np.asarray(np.arctan2(dy, dx), dtype=np.float64)


def speed(d1: ArrayLike) -> FloatArray:
    """Forward speed (m/s) ``sqrt(x'^2 + y'^2)``."""
    dx, dy = _split(d1)
    return np.asarray(np.hypot(dx, dy), dtype=np.float64)


def turn_rate(d1: ArrayLike, d2: ArrayLike) -> FloatArray:
    """Turn rate (rad/s) ``(x' y'' - y' x'') / v^2`` (the corrected sign, see the module doc).

    Where ``v == 0`` the turn rate is undefined and NaN is returned.
    """
    dx, dy = _split(d1)
    ddx, ddy = _split(d2)
    v2 = dx * dx + dy * dy
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(v2 > 0, (dx * ddy - dy * ddx) / np.where(v2 > 0, v2, 1.0), np.nan)
    return np.asarray(w, dtype=np.float64)


def wheel_speeds(
    d1: ArrayLike, d2: ArrayLike, wheel_separation: float
) -> tuple[FloatArray, FloatArray]:
    """Left and right rim speeds (m/s) ``v -/+ omega L / 2`` of the flat trajectory."""
    v = speed(d1)
    half = 0.5 * wheel_separation * turn_rate(d1, d2)
    return v - half, v + half


class FlatState:
    """Heading, speed, turn rate and wheel speeds at sample times, from (x', y') and (x'', y'')."""

    def __init__(self, d1: ArrayLike, d2: ArrayLike, wheel_separation: float) -> None:
        self.theta = heading(d1)
        self.v = speed(d1)
        self.omega = turn_rate(d1, d2)
        self.u_left, self.u_right = wheel_speeds(d1, d2, wheel_separation)


def flat_state(d1: ArrayLike, d2: ArrayLike, wheel_separation: float) -> FlatState:
    """Convenience constructor of :class:`FlatState`."""
    return FlatState(d1, d2, wheel_separation)
