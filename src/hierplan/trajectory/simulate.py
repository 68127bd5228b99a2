"""Offline closed loop without ROS: the mid-level executive + the robot integrated with Eqs. 6-8.

Every ``period`` the follower decides (and usually solves) from the simulated pose; in between, wheel commands are
evaluated at ``command_rate`` Hz (the node's 50 Hz) and held constant over each sub-step, and the
pose is advanced exactly along the arc (:func:`hierplan.kinematics.step`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike

from hierplan.geometry import ConvexPolygon
from hierplan.kinematics import Pose2D, step
from hierplan.status import Status
from hierplan.trajectory.errors import PlanInputError
from hierplan.trajectory.follower import Follower, FollowerConfig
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

    def to_json(self) -> dict[str, float]:
        """``{"t", "x", "y", "theta", "u_left", "u_right"}``: the trajectory file's sample."""
        return {"t": round(self.t, 6), "x": self.x, "y": self.y, "theta": self.theta,
                "u_left": self.u_left, "u_right": self.u_right}  # fmt: skip


@dataclass
class ClosedLoopResult:
    """The whole run: samples (at most 1 / command_rate apart), per-step reports and timings."""

    reached_goal: bool
    samples: list[Sample] = field(default_factory=list)
    solve_ms: list[float] = field(default_factory=list)
    cpu_ms: list[float] = field(default_factory=list)
    reports: list[StepReport] = field(default_factory=list)
    message: str = ""
    replan_requests: int = 0

    @property
    def failures(self) -> int:
        """Steps whose solve failed (fallback or stop)."""
        return sum(r.state in (PlannerState.FALLBACK, PlannerState.STOPPING) for r in self.reports)


def min_clearance(world: World, xy: ArrayLike, times: ArrayLike | None = None) -> float:
    """Smallest distance (m) from any of the points ``xy`` (k x 2) to any obstacle (negative
    inside) and to the field boundary. With ``times`` (k, s of world time) each point is
    measured against the obstacles where they are at its time (:meth:`World.at`); without,
    against the obstacles as written."""
    pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return math.inf
    if times is not None and world.motions:
        ts = np.asarray(times, dtype=np.float64).reshape(-1)
        return min(min_clearance(world.at(float(t)), p) for t, p in zip(ts, pts, strict=True))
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
    rules: FollowerConfig | None = None,
) -> ClosedLoopResult:
    """Drive the robot from ``world.start`` along the plan with the mid-level executive
    (:class:`~hierplan.trajectory.follower.Follower`, the same object the ``rhc_planner`` node
    drives) until it stops at the goal, stops after failures, or ``t_max`` seconds pass
    (default: generous in the path length).

    The pose is exact and arrives every period (the paper's fixed-rate loop: ``rules``
    default to ``solve_on_pose=False``); wheel commands are evaluated at ``command_rate`` Hz
    and held over each sub-step. A replan request (the follower stuck) has no global planner
    to answer it here: the run goes on with the same plan and the request is counted in
    ``replan_requests``; the lockstep simulator (:mod:`hierplan.sim`) closes that loop.

    Raises:
        PlanInputError: an unusable plan or configuration, or ``command_rate`` not a multiple of
            ``1 / period`` within 1 %.
    """
    cfg = config or (planner.config if planner is not None else RHCConfig())
    rules = replace(rules or FollowerConfig(solve_on_pose=False), rhc=cfg)
    follower = Follower(world.robot, rules, planner=planner)
    rhc = follower.planner
    out0 = follower.on_plan(sets, waypoints, plan_id=0)
    if out0.status is Status.INVALID_INPUT:
        raise PlanInputError(out0.message)
    wp = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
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
        follower.on_pose((pose.x, pose.y, pose.theta), stamp=t, now=t)
        dec = follower.tick(t)
        if dec.replan is not None:
            out.replan_requests += 1
        rep = dec.report
        if rep is not None:
            out.reports.append(rep)
            if rep.solve_ms > 0:
                out.solve_ms.append(rep.solve_ms)
                out.cpu_ms.append(rep.cpu_ms)
        stopped = True
        for i in range(n_sub):
            ts = t + i * dt
            cmd = follower.command(ts)
            ul, ur = cmd.left, cmd.right
            stopped = stopped and (ul, ur) == (0.0, 0.0)
            out.samples.append(Sample(ts, pose.x, pose.y, pose.theta, ul, ur))
            pose = step(pose, ul, ur, L, dt)
        k += 1
        t_next = k * cfg.period
        stopped = stopped and rhc.stopped(t_next)
        stopped_for = stopped_for + cfg.period if stopped else 0.0
        if rhc.goal_reached and rhc.stopped(t_next):
            out.reached_goal = True
            out.message = "goal reached"
            break
        failing = rep is not None and rep.state is PlannerState.STOPPING
        if failing and stopped_for >= 2.0 and not follower.recovering and rules.stuck_time <= 0:
            out.message = f"stopped after a failed solve: {rep.message if rep else ''}"
            break
        if t_next > t_max:
            code, why = follower.status
            out.message = f"time limit {t_max:.1f} s reached before the goal ({code.name}: {why})"
            break
    t_end = k * cfg.period
    cmd = follower.command(t_end)
    out.samples.append(Sample(t_end, pose.x, pose.y, pose.theta, cmd.left, cmd.right))
    return out
