"""A posteriori check of a solved trajectory: the certificate that makes a plan executable.

The OCP enforces the wheel limits only at collocation points; :func:`certify` checks them, the
forward speed and the feasible sets on a dense grid, and the set membership of every control
point (which, by the convex-hull property, proves the *continuous* curve is inside the sets).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hierplan.geometry import ConvexPolygon
from hierplan.trajectory.bspline import SplineTrajectory
from hierplan.trajectory.flatness import wheel_speeds
from hierplan.world import Robot

__all__ = ["Certificate", "certify"]


class _Start(Protocol):
    @property
    def x(self) -> float: ...
    @property
    def y(self) -> float: ...
    @property
    def theta(self) -> float: ...


@dataclass(frozen=True)
class Certificate:
    """What the dense check found. Margins in metres (positive = inside), speeds in m/s."""

    ok: bool
    reason: str
    set_margin: float
    min_wheel: float
    max_wheel: float
    min_speed: float


def certify(
    traj: SplineTrajectory,
    piece_sets: Sequence[ConvexPolygon],
    robot: Robot,
    state: _Start | None = None,
    tol: float = 1e-6,
    samples_per_piece: int = 25,
) -> Certificate:
    """Check ``traj`` against the sets of its pieces and the robot's wheel limits.

    Checks: every control point of piece ``j`` in ``piece_sets[j]`` (to ``tol`` m; for piece 0 the
    start may lie outside by as much as ``state`` does), dense samples of every piece inside its
    set, both wheel speeds within ``[min_wheel_speed, max_wheel_speed]`` (to ``tol`` m/s), speed
    strictly positive, and, when ``state`` is given, the start position (1 mm) and heading (1 mrad).
    Never raises on a bad trajectory; the reason names the first failed check.
    """
    basis = traj.basis
    cp = traj.control_points
    worst = math.inf
    reason = ""
    slack0 = 0.0
    if state is not None:
        s0 = piece_sets[0]
        slack0 = max(0.0, float(np.max(s0.A @ np.array([state.x, state.y]) - s0.b)))
        if slack0 > 0.0:
            # The OCP lets the first piece leave an edge the robot already touches for one
            # control-point step (see FeasibleSetOCP.solve); allow exactly that much here.
            kn = basis.knots
            slack0 += (kn[basis.degree + 1] - kn[1]) / basis.degree * robot.max_wheel_speed
    # Dense samples through design matrices cached per structure (a matrix product each).
    m_pieces, m1, m2 = basis.dense_grid(samples_per_piece)
    xy_all = m_pieces @ cp
    for j, s in enumerate(piece_sets):
        allow = tol + (slack0 if j == 0 else 0.0)
        pts = cp[basis.support(j).start : basis.support(j).stop]
        m = float(np.min(s.b[None, :] - pts @ s.A.T))
        worst = min(worst, m)
        if m < -allow and not reason:
            reason = f"control point of piece {j} is {-m:.2e} m outside its set"
        xy = xy_all[j * samples_per_piece : (j + 1) * samples_per_piece]
        md = float(np.min(s.b[None, :] - xy @ s.A.T))
        if md < -allow and not reason:
            reason = f"piece {j} leaves its set by {-md:.2e} m"
    d1, d2 = m1 @ cp, m2 @ cp
    v = np.hypot(d1[:, 0], d1[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        ul, ur = wheel_speeds(d1, d2, robot.wheel_separation)
    lo = float(np.nanmin(np.minimum(ul, ur))) if np.all(v > 0) else -math.inf
    hi = float(np.nanmax(np.maximum(ul, ur))) if np.all(v > 0) else math.inf
    vmin = float(v.min())
    if not reason:
        if not np.all(np.isfinite(ul)) or vmin <= 0.0:
            reason = f"speed reaches {vmin:.2e} m/s: heading undefined"
        elif lo < robot.min_wheel_speed - tol:
            reason = f"a wheel speed {lo:.4f} m/s is below the minimum {robot.min_wheel_speed}"
        elif hi > robot.max_wheel_speed + tol:
            reason = f"a wheel speed {hi:.4f} m/s is above the maximum {robot.max_wheel_speed}"
    if state is not None and not reason:
        p = cp[0]  # a clamped spline starts at its first control point
        th = math.atan2(float(d1[0, 1]), float(d1[0, 0]))
        err = abs(math.remainder(th - state.theta, 2 * math.pi))
        if math.hypot(float(p[0]) - state.x, float(p[1]) - state.y) > 1e-3:
            reason = "the trajectory does not start at the robot"
        elif err > 1e-3:
            reason = f"the start heading is off by {err:.2e} rad"
    return Certificate(not reason, reason or "ok", worst, lo, hi, vmin)
