"""Offline closed loop without ROS: RHC planner + the robot integrated with Eqs. 6-8.

Every ``period`` the planner solves from the simulated pose; in between, wheel commands are
evaluated at ``command_rate`` Hz (the node's 50 Hz) and held constant over each sub-step, and the
pose is advanced exactly along the arc (:func:`hierplan.kinematics.step`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from hierplan.geometry import ConvexPolygon
from hierplan.kinematics import Pose2D, step
from hierplan.trajectory.errors import PlanInputError
from hierplan.trajectory.rhc import PlannerState, RecedingHorizonPlanner, RHCConfig, StepReport
from hierplan.world import World

__all__ = ["ClosedLoopResult", "Sample", "min_clearance", "simulate"]


@dataclass(frozen=True)
class Sample:
    """One simulated instant: time (s), pose (m, rad) and the wheel command in force (m/s)."""

    t: float
    x: float
    y: float
    theta: float
    u_left: float
    u_right: float


@dataclass
class ClosedLoopResult:
    """The whole run: samples (at most 1 / command_rate apart), per-step reports and timings."""

    reached_goal: bool
    samples: list[Sample] = field(default_factory=list)
    solve_ms: list[float] = field(default_factory=list)
    cpu_ms: list[float] = field(default_factory=list)
    reports: list[StepReport] = field(default_factory=list)
    message: str = ""

    @property
    def failures(self) -> int:
        """Steps whose solve failed (fallback or stop)."""
        return sum(r.state in (PlannerState.FALLBACK, PlannerState.STOPPING) for r in self.reports)


def min_clearance(world: World, xy: ArrayLike) -> float:
    """Smallest distance (m) from any of the points ``xy`` (k x 2) to any obstacle (negative
    inside) and to the field boundary."""
    pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return math.inf
    edge = np.minimum(np.minimum(pts[:, 0], pts[:, 1]),
                      np.minimum(world.width - pts[:, 0], world.height - pts[:, 1]))  # fmt: skip
    best = float(edge.min())
    for poly in world.obstacles:
        best = min(best, -float(poly.margins(pts).max()))
    return best


def simulate(
    world: World,
    sets: Sequence[ConvexPolygon],
    waypoints: ArrayLike,
    config: RHCConfig | None = None,
    t_max: float | None = None,
    command_rate: float = 50.0,
    planner: RecedingHorizonPlanner | None = None,
) -> ClosedLoopResult:
    """Drive the robot from ``world.start`` along the plan until it stops at the goal, stops
    after failures, or ``t_max`` seconds pass (default: generous in the path length).

    Raises:
        PlanInputError: an unusable plan or configuration, or ``command_rate`` not a multiple of
            ``1 / period`` within 1 %.
    """
    cfg = config or RHCConfig()
    rhc = planner or RecedingHorizonPlanner(world.robot, cfg)
    rhc.set_plan(sets, waypoints)
    wp = rhc.waypoints
    length = float(np.sum(np.hypot(*np.diff(wp, axis=0).T)))
    if t_max is None:
        t_max = 3.0 * length / world.robot.max_wheel_speed + 30.0
    sub = cfg.period * command_rate
    n_sub = round(sub)
    if n_sub < 1 or abs(sub - n_sub) > 0.01 * sub:
        raise PlanInputError(
            f"command_rate {command_rate} Hz must be a multiple of 1 / period ({cfg.period} s)"
        )
    dt = cfg.period / n_sub
    pose = Pose2D(*world.start)
    out = ClosedLoopResult(reached_goal=False)
    L = world.robot.wheel_separation
    k = 0
    stopped_for = 0.0
    while True:
        t = k * cfg.period
        rep = rhc.step(t, (pose.x, pose.y, pose.theta))
        out.reports.append(rep)
        if rep.solve_ms > 0:
            out.solve_ms.append(rep.solve_ms)
            out.cpu_ms.append(rep.cpu_ms)
        for i in range(n_sub):
            ts = t + i * dt
            ul, ur = rhc.command(ts)
            out.samples.append(Sample(ts, pose.x, pose.y, pose.theta, ul, ur))
            pose = step(pose, ul, ur, L, dt)
        k += 1
        t_next = k * cfg.period
        if rhc.stopped(t_next):
            stopped_for += cfg.period
        else:
            stopped_for = 0.0
        if rhc.goal_reached and rhc.stopped(t_next):
            out.reached_goal = True
            out.message = "goal reached"
            break
        if rep.state is PlannerState.STOPPING and stopped_for >= 2.0:
            out.message = f"stopped after a failed solve: {rep.message}"
            break
        if t_next > t_max:
            out.message = f"time limit {t_max:.1f} s reached before the goal"
            break
    t_end = k * cfg.period
    out.samples.append(Sample(t_end, pose.x, pose.y, pose.theta, *rhc.command(t_end)))
    return out
