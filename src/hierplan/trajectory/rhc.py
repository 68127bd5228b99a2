"""Receding-horizon control around the feasible-set OCP (paper Sec. III.B.4, Fig. 11).

Every period ``dT`` the planner solves the OCP from the measured pose over the horizon ``T``
towards the current waypoint and the robot follows the new trajectory until the next solve. The
waypoint advances once the cost-to-go (the distance between the end of the plan and the
waypoint) falls below ``advance_threshold``. Pieces are assigned to feasible sets by following
the robot's progress: the first piece gets the furthest set (in order) that contains the robot,
each later piece moves on to the next set once the guess (the previous plan shifted by ``dT``)
puts all of that piece's control points inside it. When the waypoint is beyond the last assigned
set the end of the plan is pulled into that set's overlap with the next one, so the following
solve can assign pieces there.

Failure handling: a failed or uncertified solve is retried once, cold, from a fresh rollout and
without continuity; if that fails too, the robot keeps following the last certified trajectory while it
has enough time left, and otherwise performs a *controlled stop*: it keeps travelling along the
last certified path (so it stays inside the sets) with both wheel speeds scaled by a factor that
falls linearly from 1 to 0 over ``stop_time`` seconds. Every command goes through
:func:`clamp_wheels`, so a command outside ``[min_wheel_speed, max_wheel_speed]`` is never issued
(the pair (0, 0), motors stopped, is always allowed).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import Point, Polygon
from shapely.ops import nearest_points

from hierplan.geometry import ConvexPolygon
from hierplan.trajectory.bspline import SplineTrajectory
from hierplan.trajectory.errors import PlanInputError
from hierplan.trajectory.flatness import wheel_speeds
from hierplan.trajectory.guess import rollout_guess, shifted_guess
from hierplan.trajectory.ocp import FeasibleSetOCP, InitialState, OCPConfig, OCPResult
from hierplan.world import Robot

__all__ = [
    "PlannerState",
    "RHCConfig",
    "RecedingHorizonPlanner",
    "StepReport",
    "assign_sets",
    "clamp_wheels",
    "plan_problem",
]

FloatArray = NDArray[np.float64]


class PlannerState(enum.Enum):
    """What the planner is doing after a step (maps onto ``PlannerStatus`` codes in the node)."""

    NO_PLAN = "no_plan"
    OK = "ok"
    FALLBACK = "fallback"  # solve failed, following the last certified trajectory
    STOPPING = "stopping"  # solve failed, controlled stop
    GOAL_REACHED = "goal_reached"


@dataclass(frozen=True)
class RHCConfig:
    """Receding-horizon settings (seconds, metres).

    Attributes:
        period: ``dT``, time between solves.
        advance_threshold: cost-to-go (m) below which the next waypoint becomes the target.
        goal_tolerance: the goal is reached when the robot is this close to the last waypoint.
        stop_time: duration of a controlled stop from full speed.
        ocp: the OCP structure; its ``horizon`` is ``T``.
    """

    period: float = 0.1
    advance_threshold: float = 0.05
    goal_tolerance: float = 0.05
    stop_time: float = 0.5
    ocp: OCPConfig = field(default_factory=OCPConfig)

    @property
    def horizon(self) -> float:
        """``T`` in seconds."""
        return self.ocp.horizon

    def with_horizon(self, horizon: float) -> RHCConfig:
        """A copy with another horizon ``T`` (s)."""
        return replace(self, ocp=replace(self.ocp, horizon=horizon))

    def validate(self) -> None:
        """Raise :class:`PlanInputError` naming the first unusable field."""
        for name in ("period", "advance_threshold", "goal_tolerance", "stop_time"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise PlanInputError(f"{name} must be a positive number, got {v}")
        if self.period >= self.horizon:
            raise PlanInputError(
                f"period {self.period} s must be shorter than the horizon {self.horizon} s"
            )
        self.ocp.validate()


@dataclass(frozen=True)
class StepReport:
    """Result of one receding-horizon step."""

    state: PlannerState
    message: str
    solve_ms: float
    cpu_ms: float
    iterations: int
    solver_status: str
    waypoint_index: int
    piece_sets: tuple[int, ...]
    trajectory: SplineTrajectory | None


def plan_problem(sets: Sequence[ConvexPolygon], waypoints: ArrayLike) -> str:
    """Why a global plan (sets start -> goal, waypoints k x 2 in m) cannot be followed, or ""."""
    wp = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
    if len(sets) == 0:
        return "the plan has no feasible sets"
    if wp.shape[0] < 2:
        return f"the plan needs at least 2 waypoints, got {wp.shape[0]}"
    if not np.all(np.isfinite(wp)):
        return "a waypoint is NaN or infinite"
    return ""


def clamp_wheels(u_left: float, u_right: float, robot: Robot) -> tuple[float, float]:
    """The wheel command actually sent: NaN -> stop, else clipped into the robot's limits.

    Zero on both wheels (stop) is always allowed; any other value is clipped into
    ``[min_wheel_speed, max_wheel_speed]`` (m/s).
    """
    if not (math.isfinite(u_left) and math.isfinite(u_right)):
        return 0.0, 0.0
    if u_left == 0.0 and u_right == 0.0:
        return 0.0, 0.0
    lo, hi = robot.min_wheel_speed, robot.max_wheel_speed
    return float(min(max(u_left, lo), hi)), float(min(max(u_right, lo), hi))


def assign_sets(
    control_points: FloatArray, support: Sequence[range], sets: Sequence[ConvexPolygon], first: int
) -> list[int]:
    """Monotone piece -> set indices from a guess: piece ``j`` moves on to the furthest later
    set that holds all of its control points (``support[j]``, to 1 mm)."""
    out: list[int] = []
    k = first
    for sup in support:
        pts = control_points[list(sup)]
        # The furthest later set holding the whole piece: consecutive pieces only need their
        # shared control points in both sets, so thin sliver sets in between may be skipped.
        for k2 in range(len(sets) - 1, k, -1):
            if all(sets[k2].contains(p, tol=1e-3) for p in pts):
                k = k2
                break
        out.append(k)
    return out


def _overlap_target(a: ConvexPolygon, b: ConvexPolygon, point: FloatArray) -> FloatArray | None:
    """The point of ``a ∩ b`` (shrunk by 1 cm where possible) nearest to ``point``."""
    v = a.intersection(b)  # convex clipping: GEOS's overlay can fail on shared edges
    if v.shape[0] < 3:
        return None
    inter = Polygon(v)
    if inter.area <= 0:
        return None
    shrunk = inter.buffer(-0.01)
    region = shrunk if (not shrunk.is_empty and shrunk.area > 0) else inter
    near = nearest_points(region, Point(float(point[0]), float(point[1])))[0]
    return np.array([near.x, near.y])


@dataclass(frozen=True)
class _Motion:
    """The trajectory followed; during a controlled stop (its start time, the local time and
    the speed scale then, its duration); and its launch ramp (see
    :meth:`RecedingHorizonPlanner.command`)."""

    trajectory: SplineTrajectory | None
    stop: tuple[float, float, float, float] | None
    launch: _Launch | None = None


@dataclass(frozen=True)
class _Launch:
    """Both wheel speeds of a trajectory scaled by ``s(e) = min(1, s0 + rate e)`` at ``e``
    seconds after its start, its local time advancing by ``s`` (the distance covered): the
    robot drives the planned curve (the scale keeps the curvature) while motors that ramp at a
    bounded rate catch up with the plan's wheel speeds, instead of lagging off the curve."""

    s0: float
    rate: float

    def at(self, e: float) -> tuple[float, float]:
        """Scale and local time (s) at ``e >= 0`` seconds after the start."""
        e1 = (1.0 - self.s0) / self.rate
        if e < e1:
            return self.s0 + self.rate * e, self.s0 * e + 0.5 * self.rate * e * e
        return 1.0, e - 0.5 * (1.0 - self.s0) * e1


def launch_scale(planned: tuple[float, float], wheels: tuple[float, float], step: float) -> float:
    """The largest ``s`` in ``[0, 1]`` with ``|s u_w - c_w| <= step`` for both wheels (planned
    ``u``, current ``c``, m/s): where a launch ramp starts; 1 when none is (the plan then starts
    with the jump, as with no ramp)."""
    lo, hi = 0.0, 1.0
    for u, c in zip(planned, wheels, strict=True):
        if abs(u) < 1e-12:
            if abs(c) > step:
                return 1.0
            continue
        a, b = sorted(((c - step) / u, (c + step) / u))
        lo, hi = max(lo, a), min(hi, b)
    return hi if lo <= hi else 1.0


class RecedingHorizonPlanner:
    """Stateful RHC loop: :meth:`set_plan`, then :meth:`step` every period and :meth:`command`
    as often as wheel commands are needed (times in seconds on one clock).

    Raises:
        PlanInputError: (constructor) an unusable configuration.
    """

    def __init__(self, robot: Robot, config: RHCConfig | None = None) -> None:
        self.robot = robot
        self.config = config or RHCConfig()
        self.config.validate()
        self.ocp = FeasibleSetOCP(robot, self.config.ocp)
        self._phases = max(1, round(self.config.ocp.piece_time / self.config.period))
        self.ocp.phases = tuple(
            k * self.config.ocp.piece_time / self._phases for k in range(self._phases)
        )
        self.basis = self.ocp.basis
        self.sets: list[ConvexPolygon] = []
        self.waypoints: FloatArray = np.zeros((0, 2))
        self.waypoint_index = 0
        self.progress = 0
        self.goal_reached = False
        # What the wheel commands follow, replaced as ONE attribute so that a thread calling
        # command() while another runs step() always sees a consistent pair.
        self._motion = _Motion(None, None)
        self._epoch: float | None = None
        self._assigned: list[tuple[float, float, int]] = []

    # -- inputs -------------------------------------------------------------------------------

    def set_plan(self, sets: Sequence[ConvexPolygon], waypoints: ArrayLike) -> None:
        """Install a global plan: sets ordered start..goal, waypoints (k x 2, m) start..goal.

        Progress restarts at the first set and the second waypoint; the current trajectory is
        kept so that the next solve continues smoothly.

        Raises:
            PlanInputError: no sets, fewer than 2 waypoints, or non-finite waypoints.
        """
        wp = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
        problem = plan_problem(sets, wp)
        if problem:
            raise PlanInputError(problem)
        self.sets = list(sets)
        self._assigned = []  # set indices of the old plan refer to the old sets
        self.waypoints = wp
        self.waypoint_index = 1
        self.progress = 0
        self.goal_reached = False

    @property
    def has_plan(self) -> bool:
        """Whether a global plan is installed."""
        return bool(self.sets)

    @property
    def trajectory(self) -> SplineTrajectory | None:
        """The last certified trajectory being followed (or stopped along), if any."""
        return self._motion.trajectory

    @property
    def _stop(self) -> tuple[float, float, float, float] | None:
        return self._motion.stop

    @property
    def stopping(self) -> bool:
        """Whether a controlled stop is in progress (or finished)."""
        return self._motion.stop is not None

    def halt(self) -> None:
        """Forget the trajectory: commands are (0, 0) until the next successful solve (e.g. on
        a stale pose), which then starts without continuity."""
        self._motion = _Motion(None, None)

    # -- outputs ------------------------------------------------------------------------------

    def command(self, t: float) -> tuple[float, float]:
        """Left and right rim speeds (m/s) to apply at time ``t``, always within the limits.

        A trajectory that starts at wheel speeds far from those being followed when it was
        solved (from rest, or turning hard at once) is launched: both of its wheel speeds are
        scaled by a factor that starts where the motors are and grows at the rate the motors'
        acceleration allows (``robot.max_wheel_acceleration / u_max`` per second), its local
        time advancing by the distance covered. The scale keeps the curvature, so the robot
        drives the certified curve, only later; without it a plan that turns hard from rest
        asks for wheel speeds ramp-limited motors reach a quarter second later, and the robot
        leaves the curve the sets were proved for.

        Never past the end of the followed trajectory: when no newer trajectory replaced it by
        half a stop time before its end, the commands follow a controlled stop along the same
        curve that begins then and ends at the curve's end (both wheel speeds fall linearly to
        0 over ``stop_time`` while the local time advances by the distance covered). So a robot
        whose solves keep failing, or take longer than what is left of the trajectory, stops
        on the certified curve instead of driving on at the end's speeds. Stateless in ``t``:
        safe to call from another thread than :meth:`step`.
        """
        motion = self._motion  # one read: see __init__
        traj, stop = motion.trajectory, motion.stop
        if traj is None:
            return 0.0, 0.0
        ts = self.config.stop_time
        if stop is None:
            t_end = self.end_stop_time(traj)
            if t > t_end:
                stop = (t_end, *self._local(motion, t_end)[::-1], ts)
        if stop is not None:
            t0, tau0, s0, ts = stop

            e = max(0.0, t - t0)
            if e >= ts:
                return 0.0, 0.0
            scale = s0 * (1.0 - e / ts)
            tau = tau0 + s0 * (e - 0.5 * e * e / ts)
        else:
            scale, tau = self._local(motion, t)
        tau = min(max(tau, 0.0), traj.basis.horizon)
        ul, ur = wheel_speeds(traj.local(tau, 1), traj.local(tau, 2), self.robot.wheel_separation)
        ul_s, ur_s = scale * float(ul), scale * float(ur)
        if (
            stop is not None
            and self.robot.min_wheel_speed > 0
            and (min(ul_s, ur_s) < self.robot.min_wheel_speed)
        ):
            return 0.0, 0.0  # cannot creep below the minimum: stop the motors
        return clamp_wheels(ul_s, ur_s, self.robot)

    @staticmethod
    def _local(motion: _Motion, t: float) -> tuple[float, float]:
        """Speed scale and local time (s) of ``motion``'s trajectory at ``t``, its launch
        ramp included."""
        assert motion.trajectory is not None
        e = t - motion.trajectory.start_time
        if motion.launch is None:
            return 1.0, e
        return motion.launch.at(max(e, 0.0))

    def end_stop_time(self, traj: SplineTrajectory) -> float:
        """When (s) the controlled stop at the end of ``traj`` begins unless a newer trajectory
        replaces it: half a stop time before its end (the stop then ends on its end)."""
        return traj.end_time - 0.5 * self.config.stop_time

    def ending(self, t: float) -> bool:
        """Whether at ``t`` the commands are in the end-of-trajectory stop (no newer
        trajectory arrived in time), as opposed to following it or an explicit stop."""
        motion = self._motion
        traj = motion.trajectory
        return traj is not None and motion.stop is None and t > self.end_stop_time(traj)

    def stopped(self, t: float) -> bool:
        """Whether the commands at ``t`` are (0, 0)."""
        return self.command(t) == (0.0, 0.0)

    def _launch(self, traj: SplineTrajectory, wheels: tuple[float, float]) -> _Launch | None:
        """The launch ramp of a new trajectory whose first wheel speeds are more than one
        command period's ramp (0.02 s) from ``wheels``, the command when it was solved."""
        r = self.robot
        u0 = wheel_speeds(traj.local(0.0, 1), traj.local(0.0, 2), r.wheel_separation)
        planned = (float(u0[0]), float(u0[1]))
        step = r.max_wheel_acceleration * 0.02
        if max(abs(planned[0] - wheels[0]), abs(planned[1] - wheels[1])) <= step:
            return None
        s0 = launch_scale(planned, wheels, step)
        if s0 >= 1.0:
            return None
        return _Launch(s0, r.max_wheel_acceleration / r.max_wheel_speed)

    # -- the step -----------------------------------------------------------------------------

    def _begin_stop(self, t: float, duration: float | None = None) -> None:
        motion = self._motion
        if motion.stop is None and motion.trajectory is not None:
            scale, tau = self._local(motion, t)
            ts = self.config.stop_time if duration is None else duration
            self._motion = _Motion(motion.trajectory, (t, tau, scale, ts))

    def brake(self, t: float) -> None:
        """Stop along the followed curve from ``t`` as fast as the motors' ramp allows (full
        speed to rest in ``max_wheel_speed / max_wheel_acceleration`` seconds): for a pose that
        is late, where the curve is still certified but no measurement says where the robot
        is on it. The next successful :meth:`step` drives on (launched from the wheels then)."""
        r = self.robot
        self._begin_stop(t, r.max_wheel_speed / r.max_wheel_acceleration)

    def _current_set(self, p: FloatArray) -> int:
        # The furthest set (at or after the progress so far) that holds the robot clearly
        # inside (a robot on a set's edge would start the plan on that edge); else the
        # furthest that holds it at all; else the set it is least outside of.
        clear = 3.0 * self.config.ocp.set_margin
        margins = [s.margin(p) for s in self.sets]
        for need in (clear, -1e-3):
            ks = [k for k in range(self.progress, len(self.sets)) if margins[k] >= need]
            if ks:
                return max(ks)
        return int(np.argmax(margins))

    def _carry_sets(
        self, t: float, basis: Any, guess: FloatArray, supports: Sequence[range]
    ) -> tuple[list[int], int]:
        """Sets of the new pieces and how many were carried over: a piece on the same grid
        interval as a piece of the last plan keeps that piece's set; the pieces beyond the last
        plan are assigned from the guess."""
        bp = t + basis.breakpoints
        out: list[int] = []
        n_old = 0
        for j in range(basis.pieces):
            mid = 0.5 * (bp[j] + bp[j + 1])
            old = [kk for (a, b, kk) in self._assigned if a - 1e-6 <= mid <= b + 1e-6]
            if old:
                out.append(max(old[0], out[-1] if out else 0))
                n_old += 1
            else:
                first = out[-1] if out else self.progress
                out.extend(assign_sets(guess, supports[j:], self.sets, first))
                break
        return out, n_old

    def _target(self, wp: FloatArray, last: int) -> FloatArray:
        """The waypoint, or, when it lies beyond the last piece's set, the point nearest to it
        in that set's overlap with the furthest later set it meets (so the next solve can assign
        pieces there)."""
        if self.sets[last].contains(wp, 1e-3):
            return wp
        for k2 in range(len(self.sets) - 1, last, -1):
            pulled = _overlap_target(self.sets[last], self.sets[k2], wp)
            if pulled is not None:
                return pulled
        return wp

    def _with_cold_plans(
        self,
        plans: list[tuple[InitialState, FloatArray, bool, list[int]]],
        basis: Any,
        supports: Sequence[range],
        route: Sequence[Any],
        p: FloatArray,
        th: float,
    ) -> Iterator[tuple[InitialState, FloatArray, bool, list[int]]]:
        """The warm plans, then -- built only when those all failed, since the rollout costs
        about as much CPU as a warm solve -- the cold ones: a fresh rollout, sets assigned from
        it, no continuity; in an overlap of several sets (e.g. at a corner where thin sets meet)
        also starting from each other set that holds the robot."""
        yield from plans
        fresh = rollout_guess(basis, self.robot, (float(p[0]), float(p[1]), th), route)
        starts = [
            self.progress,
            *[
                k
                for k in range(len(self.sets) - 1, -1, -1)
                if k != self.progress and self.sets[k].contains(p, 0.001)
            ][:2],
        ]
        for first in starts:
            yield (
                InitialState(float(p[0]), float(p[1]), th),
                fresh,
                False,
                assign_sets(fresh, supports, self.sets, first),
            )

    def _skip_passed(self, p: FloatArray, window: float = 0.5) -> None:
        """Advance the target past waypoints the robot itself has passed.

        The target normally advances when a plan's end comes within ``advance_threshold`` of
        it; a robot that drives past a waypoint (closely spaced waypoints at an inflated
        corner) without that ever happening would aim back at a point behind it, which a
        non-reversing robot approaches by crawling forward away from it. So: the segment of
        the path nearest to the robot, among those starting at most ``window`` (m) along the
        path from the current target, decides; every waypoint before that segment's end is
        passed. Ties go to the earlier segment, so a waypoint the robot stands on is not
        skipped.
        """
        wps = self.waypoints
        k = self.waypoint_index
        if k >= len(wps) - 1:
            return
        best, seg, run = math.inf, k - 1, 0.0
        for j in range(max(k - 1, 0), len(wps) - 1):
            if j > k:
                run += float(np.hypot(*(wps[j] - wps[j - 1])))
                if run > window:
                    break
            a, b = wps[j], wps[j + 1]
            d = b - a
            dd = float(d @ d)
            t = 0.0 if dd == 0.0 else min(max(float((p - a) @ d) / dd, 0.0), 1.0)
            dist = float(np.hypot(*(a + t * d - p)))
            if dist < best - 1e-9:
                best, seg = dist, j
        self.waypoint_index = max(k, seg + 1)

    def _report(
        self, state: PlannerState, msg: str, res: OCPResult | None, sets: Sequence[int] = ()
    ) -> StepReport:
        return StepReport(
            state=state,
            message=msg,
            solve_ms=res.solve_ms if res else 0.0,
            cpu_ms=res.cpu_ms if res else 0.0,
            iterations=res.iterations if res else 0,
            solver_status=res.status if res else "",
            waypoint_index=self.waypoint_index,
            piece_sets=tuple(sets),
            trajectory=self.trajectory,
        )

    def step(self, t: float, pose: Sequence[float]) -> StepReport:
        """One receding-horizon step at time ``t`` (s) from the measured ``pose`` (x, y, theta).

        Raises:
            PlanInputError: the pose is not three finite numbers.
        """
        if len(pose) != 3 or not all(math.isfinite(float(v)) for v in pose):
            raise PlanInputError(f"pose must be three finite numbers (x, y, theta), got {pose!r}")
        x, y, th = (float(v) for v in pose)
        # What the motors follow at t: a new plan starting far from it is launched (command).
        wheels = self.command(t)
        if not self.has_plan:
            return self._report(PlannerState.NO_PLAN, "no global plan yet", None)
        goal = self.waypoints[-1]
        if self.goal_reached or math.hypot(goal[0] - x, goal[1] - y) <= self.config.goal_tolerance:
            if not self.goal_reached:
                self.goal_reached = True
                self._begin_stop(t)
            return self._report(PlannerState.GOAL_REACHED, "within tolerance of the goal", None)

        p = np.array([x, y])
        self._skip_passed(p)
        self.progress = self._current_set(p)
        traj = self.trajectory
        # Piece boundaries stay on one absolute grid (epoch + i T/N): the solve at time t uses
        # the structure whose first piece ends at the next grid point, so the previous plan,
        # restricted to the new horizon, is exactly representable and keeps its sets.
        if self._epoch is None or traj is None:
            self._epoch = t
        dp = self.config.ocp.piece_time
        k = round(((t - self._epoch) % dp) / dp * self._phases) % self._phases
        phase = self.ocp.phases[k]
        basis = self.ocp.phase_basis(phase)
        cont: InitialState | None = None
        if (
            traj is not None
            and self._stop is None
            and traj.start_time <= t <= self.end_stop_time(traj)
        ):
            # What the robot does now: the plan at its (launch-ramped) local time and scale.
            scale, tau = self._local(self._motion, t)
            d1, d2 = scale * traj.local(tau, 1), scale * scale * traj.local(tau, 2)
            v = float(np.hypot(d1[0], d1[1]))
            if v > 0:
                tx, ty = d1 / v
                a_t, a_n = float(d2 @ np.array([tx, ty])), float(d2 @ np.array([-ty, tx]))

                c, s = math.cos(th), math.sin(th)
                acc = (a_t * c - a_n * s, a_t * s + a_n * c)
                cont = InitialState(x, y, th, speed=v, accel=acc)
        route = [p, *self.waypoints[self.waypoint_index :]]
        supports = [basis.support(j) for j in range(basis.pieces)]
        plans: list[tuple[InitialState, FloatArray, bool, list[int]]] = []
        if traj is not None and traj.end_time > t:
            guess = shifted_guess(traj, basis, t)
            guess += p - guess[0]
            start = cont or InitialState(x, y, th)
            assign, n_old = self._carry_sets(t, basis, guess, supports)
            plans.append((start, guess, cont is not None, assign))
            if n_old < len(assign) and assign[n_old:] != [assign[n_old - 1]] * (
                len(assign) - n_old
            ):
                # The conservative variant: the new tail stays in the last plan's final set,
                # which the last plan shows to be reachable (recursive feasibility).
                keep = assign[:n_old] + [assign[n_old - 1]] * (len(assign) - n_old)
                plans.append((start, guess, cont is not None, keep))
        wp = self.waypoints[self.waypoint_index]
        res: OCPResult | None = None
        total_ms = total_cpu = 0.0
        # With the SQP, every variant is tried with the SQP alone first and IPOPT only when all
        # of them failed: a failed IPOPT solve runs to its iteration limit (100-300 ms), while
        # the next variant's SQP usually succeeds in a few milliseconds (in the unknown
        # scenario, after a new plan, the warm variants often fail and a cold one succeeds).
        sqp_first = self.config.ocp.solver == "sqpmethod" and isinstance(self.ocp, FeasibleSetOCP)
        failed: list[tuple[InitialState, FloatArray, bool, list[int]]] = []
        candidates = self._with_cold_plans(plans, basis, supports, route, p, th)
        for state, g, warm, assign in candidates:
            target = self._target(wp, assign[-1])
            piece_sets = [self.sets[k] for k in assign]
            res = self.ocp.solve(
                state,
                target,
                piece_sets,
                g,
                start_time=t,
                warm=warm,
                phase=phase,
                backend="sqpmethod" if sqp_first else None,
            )
            total_ms += res.solve_ms
            total_cpu += res.cpu_ms
            if res.ok:
                break
            failed.append((state, g, warm, assign))
        else:
            for state, g, _warm, assign in failed if sqp_first else []:
                target = self._target(wp, assign[-1])
                piece_sets = [self.sets[k] for k in assign]
                res = self.ocp.solve(
                    state, target, piece_sets, g, start_time=t, phase=phase, backend="ipopt"
                )
                total_ms += res.solve_ms
                total_cpu += res.cpu_ms
                if res.ok:
                    res = replace(
                        res, status=f"{res.status} (IPOPT, after the SQP failed on every variant)"
                    )
                    break
        assert res is not None
        res = replace(res, solve_ms=total_ms, cpu_ms=total_cpu)
        if res.ok and res.trajectory is not None:
            self._motion = _Motion(res.trajectory, None, self._launch(res.trajectory, wheels))
            bp = t + basis.breakpoints
            self._assigned = [(bp[j], bp[j + 1], kk) for j, kk in enumerate(assign)]
            end = res.trajectory.local(basis.horizon)
            if (
                math.hypot(end[0] - wp[0], end[1] - wp[1]) < self.config.advance_threshold
                and self.waypoint_index < len(self.waypoints) - 1
            ):
                self.waypoint_index += 1
            return self._report(PlannerState.OK, "ok", res, assign)
        why = f"solve failed ({res.status})"
        if traj is not None and self._stop is None:
            reserve = 0.5 * self.config.stop_time + self.config.period
            if traj.end_time - t >= reserve:
                return self._report(
                    PlannerState.FALLBACK, f"{why}: following the last certified trajectory", res
                )
        self._begin_stop(t)
        return self._report(PlannerState.STOPPING, f"{why}: controlled stop", res, assign)
