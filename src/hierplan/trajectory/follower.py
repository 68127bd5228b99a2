"""The mid-level executive: every decision of the robot's follower, driven by events.

:class:`Follower` wraps the receding-horizon planner (:class:`RecedingHorizonPlanner`) with the
rules that decide a closed-loop run, so the ``rhc_planner`` node, the offline loop
(:func:`hierplan.trajectory.simulate`) and the lockstep simulator (:mod:`hierplan.sim`) drive
the same object and measure the same controller:

- plan intake (:meth:`Follower.on_plan`): a global plan is checked and its waypoints
  conditioned (:func:`condition_waypoints`); a malformed or empty plan never replaces a good
  one, while an honest "unreachable" from the global planner drops the plan and stops;
- pose intake (:meth:`Follower.on_pose`): non-finite poses are refused, a pose that jumps
  farther than the robot can have travelled is held as suspect until a second pose confirms
  it, and the return value says whether a solve is due now (``solve_on_pose``);
- the choice to solve now or skip (:meth:`Follower.tick`, at a new pose or every period):
  never twice for one pose, never sooner than ``min_solve_interval`` after the last solve;
- stale-pose rules: a pose received longer than ``pose_timeout`` ago, or measured (stamped)
  that long ago, stops the wheels (STALE_INPUT);
- the end-of-trajectory stop (inside :meth:`RecedingHorizonPlanner.command`) and the
  controlled stop after failed solves;
- stuck detection, the recovery pivot (:func:`~hierplan.trajectory.recovery.plan_pivot`) and
  replan requests (:class:`ReplanRequest`, for the global executive).

Times are seconds on one clock, passed in (``now``): nothing here reads a clock. Poses carry
an opaque ``tag`` (the node's message stamp) that comes back with every command computed
from a trajectory solved from that pose.

Threads: :meth:`command` may run in one thread (the command timer) while :meth:`tick` runs in
another (the solver); the shared state is guarded by one lock that is never held during a
solve. :meth:`on_plan`, :meth:`on_pose` and :meth:`tick` are called from any thread, but
:meth:`tick` and :meth:`reconfigure` by one thread at a time.
"""

from __future__ import annotations

import enum
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from shapely.geometry import LineString

from hierplan.errors import HierplanError
from hierplan.geometry import ConvexPolygon
from hierplan.status import Status
from hierplan.trajectory.bspline import SplineTrajectory
from hierplan.trajectory.errors import PlanInputError
from hierplan.trajectory.recovery import PIVOT_MARGIN, Pivot, plan_pivot, union_margin
from hierplan.trajectory.rhc import (
    PlannerState,
    RecedingHorizonPlanner,
    RHCConfig,
    StepReport,
    plan_problem,
)
from hierplan.world import MAP_FRAMES, Robot

__all__ = [
    "MAX_PLAN_SETS",
    "MAX_PLAN_WAYPOINTS",
    "MAX_SET_VERTICES",
    "Follower",
    "FollowerConfig",
    "FollowerOutput",
    "ReplanRequest",
    "Trigger",
    "WheelCommand",
    "condition_waypoints",
    "plan_size_problem",
]

#: The frames a pose or a plan may come in (see :data:`hierplan.world.MAP_FRAMES`).
FRAMES = MAP_FRAMES

#: Limits on one plan message, checked before any geometry is built from it (a convex set of
#: 10,000 vertices costs a second of CPU to build): a global planner's sets have a few dozen
#: vertices and a plan a few hundred sets.
MAX_PLAN_SETS = 1000
MAX_SET_VERTICES = 256
MAX_PLAN_WAYPOINTS = 10000


def plan_size_problem(n_sets: int, vertex_counts: Sequence[int], n_waypoints: int) -> str:
    """Why a plan of this size is refused before it is converted ("" when it is not)."""
    if n_sets > MAX_PLAN_SETS:
        return f"{n_sets} feasible sets (at most {MAX_PLAN_SETS})"
    big = [i for i, n in enumerate(vertex_counts) if n > MAX_SET_VERTICES]
    if big:
        return f"set {big[0]} has {vertex_counts[big[0]]} vertices (at most {MAX_SET_VERTICES})"
    if n_waypoints > MAX_PLAN_WAYPOINTS:
        return f"{n_waypoints} waypoints (at most {MAX_PLAN_WAYPOINTS})"
    return ""


class Trigger(enum.Enum):
    """Why :meth:`Follower.tick` runs: a new pose arrived, or the period timer fired."""

    POSE = "pose"
    PERIOD = "period"


@dataclass(frozen=True)
class FollowerConfig:
    """The follower's rules (seconds, metres, m/s).

    Attributes:
        rhc: the receding-horizon planner's settings (period ``dT``, horizon, stop time, ...).
        solve_on_pose: solve as soon as a new pose arrives (else only every period, the
            paper's fixed-rate loop).
        min_solve_interval: a pose arriving sooner than this after the last solve began is
            skipped (not solved from later).
        pose_timeout: stop when the newest pose was received, or measured, longer ago.
        brake_after: a pose received longer ago than this (and not yet ``pose_timeout``)
            brakes the robot along the followed curve at the motors' ramp (the curve is
            certified; only the measurement is late), so a dead camera or localiser leaves
            the robot at rest within about ``brake_after`` + 0.25 s; the next solve from a
            fresh pose drives on. 0: off (only ``pose_timeout``).
        stuck_time: stopped with every solve failing for this long: recover (0: never).
        pivot_speed: rim speed of the moving wheel in a recovery pivot (capped at the max).
        waypoint_tolerance: simplification tolerance of the plan's waypoints (0: keep all).
        waypoint_lookahead: the first target is the first waypoint at least this far along
            the path (0: the next waypoint).
        jump_slack: a pose farther than ``max speed x elapsed time + jump_slack`` from the
            last accepted one is suspect until a second pose within ``jump_slack`` of it
            confirms it (0: accept every pose).
        retry_interval: at rest, once every solve has failed for ``stuck_time``, solve again
            at most this often (s) until one succeeds (new plans included: a replan from
            where the robot stands is tried within this time): the wheels stay stopped
            either way, and a failing solve costs the most CPU (0: every pose).
    """

    rhc: RHCConfig = field(default_factory=RHCConfig)
    solve_on_pose: bool = True
    min_solve_interval: float = 0.05
    pose_timeout: float = 0.5
    brake_after: float = 0.25
    stuck_time: float = 1.5
    pivot_speed: float = 0.06
    waypoint_tolerance: float = 0.0
    waypoint_lookahead: float = 0.0
    jump_slack: float = 0.1
    retry_interval: float = 0.5

    def validate(self) -> None:
        """Raise :class:`PlanInputError` naming the first unusable field."""
        self.rhc.validate()
        for name in ("min_solve_interval", "stuck_time", "waypoint_tolerance",
                     "waypoint_lookahead", "jump_slack", "retry_interval", "brake_after"):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise PlanInputError(f"{name} must be a number >= 0, got {v}")
        for name in ("pose_timeout", "pivot_speed"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise PlanInputError(f"{name} must be a positive number, got {v}")


@dataclass(frozen=True)
class ReplanRequest:
    """The follower cannot follow the current plan from here: plan again from the robot."""

    reason: str


@dataclass(frozen=True)
class WheelCommand:
    """Rim speeds (m/s) to apply now, and the tag of the pose whose trajectory they follow
    (``None``: a stop that follows no trajectory; stamp it with the clock)."""

    left: float
    right: float
    tag: Any = None


@dataclass(frozen=True)
class FollowerOutput:
    """What one :meth:`Follower.tick` decided.

    ``status``/``message``: the follower's current health; ``trajectory``: a trajectory solved
    in this tick (to publish), else ``None``; ``report``: the planner's step report when it
    solved; ``replan``: a request for the global planner, else ``None``; ``command``: the wheel
    command to send at once (after a new trajectory or a stop), else ``None``.
    """

    status: Status
    message: str
    trajectory: SplineTrajectory | None = None
    report: StepReport | None = None
    replan: ReplanRequest | None = None
    command: WheelCommand | None = None

    @property
    def solved(self) -> bool:
        """Whether this tick ran a solve."""
        return self.report is not None and self.report.solve_ms > 0.0


def condition_waypoints(
    waypoints: ArrayLike, tolerance: float, lookahead: float
) -> list[tuple[float, float]]:
    """The waypoints the OCP aims at, from a global plan's (start first, goal last; m).

    Waypoints closer than ``tolerance`` to the simplified path are dropped (Douglas-Peucker,
    ends kept: a grid path's cell centres along a straight run), then every waypoint after the
    start that lies less than ``lookahead`` along the path from it, except the last: the OCP
    pulls the end of each plan towards the current waypoint, and a target a few centimetres
    ahead makes the robot crawl. Safety does not depend on waypoints (the feasible sets
    constrain every plan).
    """
    pts = [(float(x), float(y)) for x, y in np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)]
    if len(pts) > 2 and tolerance > 0.0:
        simple = LineString(pts).simplify(tolerance, preserve_topology=False)
        pts = [(float(x), float(y)) for x, y in simple.coords]
    if len(pts) > 2 and lookahead > 0.0:
        run, keep = 0.0, 1
        for i in range(1, len(pts) - 1):
            run += math.dist(pts[i - 1], pts[i])
            if run >= lookahead:
                break
            keep = i + 1
        pts = [pts[0], *pts[keep:]]
    return pts


@dataclass(frozen=True)
class _Pose:
    xyt: tuple[float, float, float]
    stamp: float  # when it was measured (s)
    received: float  # when it arrived (s)
    tag: Any
    seq: int


@dataclass(frozen=True)
class _Recovery:
    pivot: Pivot
    start: tuple[float, float, float]
    began: float
    speed: float
    limit: float  # duration limit, s


_STATE_STATUS = {
    PlannerState.OK: Status.OK,
    PlannerState.FALLBACK: Status.SOLVER_FAILED,
    PlannerState.STOPPING: Status.SOLVER_FAILED,
    PlannerState.NO_PLAN: Status.NO_PLAN,
    PlannerState.GOAL_REACHED: Status.GOAL_REACHED,
}


class Follower:
    """The mid-level executive (see the module docstring).

    Raises:
        PlanInputError: (constructor, :meth:`reconfigure`) an unusable configuration.
    """

    def __init__(
        self,
        robot: Robot,
        config: FollowerConfig | None = None,
        planner: RecedingHorizonPlanner | None = None,
    ) -> None:
        self.config = config or FollowerConfig()
        self.config.validate()
        self.robot = robot
        #: The receding-horizon planner (``planner``: one built elsewhere, e.g. the
        #: monolithic baseline, for a like-for-like comparison).
        self.planner = planner or RecedingHorizonPlanner(robot, self.config.rhc)
        self._lock = threading.Lock()
        self._pose: _Pose | None = None
        self._suspect: _Pose | None = None
        self._seq = 0
        self._solved_seq = 0
        self._last_solve: float | None = None
        self._plan: tuple[list[ConvexPolygon], list[tuple[float, float]]] | None = None
        self._plan_id: int | None = None
        self._new_plan = False
        self._traj_tag: Any = None
        self._last_wheels = (0.0, 0.0)
        self._stuck_since: float | None = None
        self._failing_since: float | None = None  # at rest with every solve failing
        self._recovery: _Recovery | None = None
        self._status = (Status.NO_PLAN, "waiting for feasible_sets")

    # -- configuration --------------------------------------------------------------------------

    def warm_up(self) -> None:
        """Build every solver structure now (about 2 s of CPU) instead of at the first solve."""
        self.planner.ocp.warm_up()

    def reconfigure(self, robot: Robot, config: FollowerConfig, keep_planner: bool = False) -> None:
        """New robot geometry or rules. The plan is kept; the planner is rebuilt (the next
        solve starts without continuity) unless ``keep_planner`` and neither the robot nor
        ``config.rhc`` changed (then only the follower's rules change).

        Raises:
            PlanInputError: an unusable configuration (nothing changes then).
        """
        config.validate()
        if keep_planner and robot == self.robot and config.rhc == self.config.rhc:
            self.config = config
            return
        planner = RecedingHorizonPlanner(robot, config.rhc)
        with self._lock:
            self.robot, self.config, self.planner = robot, config, planner
            self._new_plan = self._plan is not None
            self._recovery = None
            self._stuck_since = None

    # -- state ----------------------------------------------------------------------------------

    @property
    def status(self) -> tuple[Status, str]:
        """The current health: a status and why."""
        return self._status

    @property
    def plan_id(self) -> int | None:
        """The id of the plan being followed (``None`` before the first)."""
        return self._plan_id

    @property
    def recovering(self) -> bool:
        """Whether a recovery pivot is running."""
        return self._recovery is not None

    @property
    def goal_reached(self) -> bool:
        """Whether the robot reached the plan's goal (and stopped there or is stopping)."""
        return self.planner.goal_reached

    def _set(self, code: Status, message: str) -> None:
        self._status = (code, message)

    def _out(self, **kw: Any) -> FollowerOutput:
        code, message = self._status
        return FollowerOutput(status=code, message=message, **kw)

    def _halt(self, code: Status, message: str) -> FollowerOutput:
        self.planner.halt()
        self._set(code, message)
        return self._out(command=WheelCommand(0.0, 0.0))

    # -- inputs ---------------------------------------------------------------------------------

    def on_plan(
        self,
        sets: Sequence[ConvexPolygon],
        waypoints: ArrayLike,
        plan_id: int | None = None,
        reachable: bool = True,
    ) -> FollowerOutput:
        """A global plan: feasible sets ordered start -> goal and waypoints (k x 2, m).

        ``reachable=False`` (the global planner found no path) drops the plan: the robot stops
        (NO_PLAN). A reachable plan without sets, with fewer than 2 waypoints or non-finite
        ones is malformed: INVALID_INPUT, and the plan followed so far stays.
        """
        if not reachable:
            with self._lock:
                self._plan, self._plan_id, self._new_plan = None, plan_id, False
                self._recovery = None
            return self._halt(Status.NO_PLAN, f"global plan {plan_id}: no path, no sets")
        wp = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
        problem = plan_problem(sets, wp)
        if problem:
            return self.reject("feasible_sets", problem)
        conditioned = condition_waypoints(
            wp, self.config.waypoint_tolerance, self.config.waypoint_lookahead
        )
        with self._lock:
            self._plan = (list(sets), conditioned)
            self._plan_id = plan_id
            self._new_plan = True
        return self._out()

    def reject(self, topic: str, fault: str) -> FollowerOutput:
        """A message on ``topic`` refused for ``fault`` (found here or while converting it):
        INVALID_INPUT naming both; the plan and pose followed so far stay."""
        keep = "; keeping the last valid plan" if topic == "feasible_sets" and self._plan else ""
        self._set(Status.INVALID_INPUT, f"{topic}: {fault}{keep}")
        return self._out()

    def screen_plan(
        self, frame: str, n_sets: int, vertex_counts: Sequence[int], n_waypoints: int
    ) -> FollowerOutput | None:
        """Check a plan message before any geometry is built from it: its frame (``map``, or
        empty) and its size (:func:`plan_size_problem`). The refusal (see :meth:`reject`), or
        ``None`` when the message may be converted and given to :meth:`on_plan`."""
        problem = plan_size_problem(n_sets, vertex_counts, n_waypoints)
        if frame not in FRAMES:
            problem = f"frame {frame!r} is not 'map'"
        return self.reject("feasible_sets", problem) if problem else None

    def on_pose(
        self, pose: Sequence[float], stamp: float, now: float, tag: Any = None, frame: str = "map"
    ) -> bool:
        """A measured pose (x, y m, heading rad), measured at ``stamp`` and received at ``now``
        (s). True when a solve is due now (``solve_on_pose``; call :meth:`tick` with
        :attr:`Trigger.POSE`). A non-finite pose is refused (INVALID_INPUT), a jump beyond
        what the robot can have driven is held until confirmed."""
        if frame not in FRAMES:
            self.reject("robot_pose", f"frame {frame!r} is not 'map'")
            return False
        vals = [float(v) for v in pose]
        if len(vals) != 3 or not all(math.isfinite(v) for v in [*vals, stamp, now]):
            self._set(Status.INVALID_INPUT, "robot_pose has a NaN or infinite entry; ignored")
            return False
        xyt = (vals[0], vals[1], vals[2])
        with self._lock:
            last = self._pose
            slack = self.config.jump_slack
            if last is not None and slack > 0.0:
                dt = max(0.0, stamp - last.stamp, now - last.received)
                reach = self.robot.max_wheel_speed * dt + slack
                jump = math.dist(xyt[:2], last.xyt[:2])
                if jump > reach:
                    sus = self._suspect
                    if sus is None or math.dist(xyt[:2], sus.xyt[:2]) > slack:
                        self._seq += 1
                        self._suspect = _Pose(xyt, stamp, now, tag, self._seq)
                        self._set(
                            Status.INVALID_INPUT,
                            f"robot_pose jumped {jump:.2f} m (at most {reach:.2f} m possible): "
                            "held as suspect until confirmed",
                        )
                        return False
            self._suspect = None
            self._seq += 1
            self._pose = _Pose(xyt, stamp, now, tag, self._seq)
        if not self.config.solve_on_pose:
            return False
        last_solve = self._last_solve
        return last_solve is None or now - last_solve >= self.config.min_solve_interval

    # -- the decision ---------------------------------------------------------------------------

    def tick(self, now: float, trigger: Trigger = Trigger.PERIOD) -> FollowerOutput:
        """Decide at ``now`` (s): solve from the newest pose, or skip, or stop, or recover.

        A POSE tick solves from a pose no solve has taken yet, unless the last solve began
        less than ``min_solve_interval`` ago. A PERIOD tick checks the inputs (NO_PLAN, NO_POSE,
        STALE_INPUT stop the wheels) and solves when ``solve_on_pose`` is off (every period)
        or when a pose is waiting and no solve began within the last period. While a recovery
        pivot runs nothing is solved; at rest after ``stuck_time`` of failed solves, at most
        one solve per ``retry_interval`` until one succeeds.
        """
        cfg = self.config
        with self._lock:
            pose = self._pose
            fresh = pose is not None and pose.seq > self._solved_seq
            plan, new_plan = self._plan, self._new_plan
            self._new_plan = False
            recovering = self._recovery is not None
            if recovering and pose is not None:
                self._solved_seq = pose.seq
        if recovering:
            return self._out()
        planner = self.planner
        if plan is None:
            return self._halt(Status.NO_PLAN, "no feasible sets received")
        if new_plan:
            try:
                planner.set_plan(plan[0], plan[1])
            except HierplanError as exc:
                return self._halt(Status.INVALID_INPUT, f"feasible_sets: {exc}")
        if pose is None:
            return self._halt(Status.NO_POSE, "no robot_pose received yet")
        if now - pose.received > cfg.pose_timeout:
            return self._halt(Status.STALE_INPUT, f"robot_pose is {now - pose.received:.2f} s old")
        if now - pose.stamp > cfg.pose_timeout:
            # Received recently but measured long ago (a lagging camera or /clock): a plan
            # from it would start where the robot was, not where it is.
            return self._halt(
                Status.STALE_INPUT, f"robot_pose was measured {now - pose.stamp:.2f} s ago"
            )
        last = self._last_solve
        if cfg.solve_on_pose or trigger is Trigger.POSE:
            if not fresh:
                return self._out()
            gap = cfg.min_solve_interval if trigger is Trigger.POSE else cfg.rhc.period
            if last is not None and now - last < gap:
                return self._out()
        failing = self._failing_since
        if (
            failing is not None
            and now - failing >= cfg.stuck_time
            and last is not None
            and now - last < cfg.retry_interval
        ):
            return self._out()
        return self._solve(now, pose)

    def _solve(self, now: float, pose: _Pose) -> FollowerOutput:
        planner = self.planner
        self._last_solve = now
        with self._lock:
            self._solved_seq = pose.seq
        # The plan starts at the pose's own stamp (unless that is in the future: other
        # clocks), so the latency between measurement and solve is accounted for.
        t_plan = min(pose.stamp, now)
        before = planner.trajectory
        try:
            rep = planner.step(t_plan, pose.xyt)
        except HierplanError as exc:
            return self._halt(Status.INVALID_INPUT, str(exc))
        traj = planner.trajectory
        new = traj if (traj is not None and traj is not before) else None
        command: WheelCommand | None = None
        if new is not None:
            self._traj_tag = pose.tag
            command = self.command(now)
        replan: ReplanRequest | None = None
        if rep.state in (PlannerState.FALLBACK, PlannerState.STOPPING):
            if self._last_wheels != (0.0, 0.0):
                self._failing_since = None
            elif self._failing_since is None:
                self._failing_since = now
            replan = self._check_stuck(now, pose.xyt, rep.message)
            if replan is not None:
                return self._out(trajectory=new, report=rep, replan=replan, command=command)
        else:
            self._stuck_since = self._failing_since = None
        code = _STATE_STATUS[rep.state]
        self._set(code, "following the plan" if code is Status.OK else rep.message)
        return self._out(trajectory=new, report=rep, command=command)

    # -- recovery -------------------------------------------------------------------------------

    def _check_stuck(
        self, now: float, pose: tuple[float, float, float], why: str
    ) -> ReplanRequest | None:
        """After a failed solve: when the wheels have stood and every solve failed for
        ``stuck_time``, say so, ask for a new plan from here, and pivot where there is room.
        A request when a recovery began, else ``None``."""
        limit = self.config.stuck_time
        if limit <= 0.0 or self._last_wheels != (0.0, 0.0):
            self._stuck_since = None
            return None
        if self._stuck_since is None:
            self._stuck_since = now
            return None
        if now - self._stuck_since < limit:
            return None
        self._stuck_since = None
        planner, robot = self.planner, self.robot
        x, y, th = pose
        wp = planner.waypoints[min(planner.waypoint_index, len(planner.waypoints) - 1)]
        heading = math.atan2(float(wp[1]) - y, float(wp[0]) - x)
        pivot = None
        if robot.min_wheel_speed <= 0.0:
            pivot = plan_pivot(pose, planner.sets, robot.wheel_separation, heading)
        where = f"stopped at ({x:.3f}, {y:.3f}) heading {math.degrees(th):.0f} deg"
        if pivot is None:
            action = "no room to pivot inside the feasible sets"
        else:
            action = f"pivoting {math.degrees(pivot.angle):.0f} deg {pivot.side}"
        reason = f"stuck: {why} for {limit:.1f} s, {where}; {action}; asked for a new plan"
        self._set(Status.SOLVER_FAILED, reason)
        if pivot is not None:
            speed = min(self.config.pivot_speed, robot.max_wheel_speed)
            # The heading turns at speed / L; allow twice the nominal time (wheel dynamics).
            duration = 2.0 * pivot.angle * robot.wheel_separation / speed + 0.5
            planner.halt()
            with self._lock:
                self._recovery = _Recovery(pivot, pose, now, speed, duration)
        return ReplanRequest(reason)

    def _recovery_wheels(self, now: float, rec: _Recovery) -> tuple[float, float] | None:
        """The pivot's wheels, or ``None`` when it ended: turned by the planned angle, the
        measured centre within the pivot margin of the set's edge, its time limit, or no fresh
        pose -- always ending with the wheels stopped."""
        pose = self._pose
        planner = self.planner
        end = ""
        if pose is None or now - pose.received > self.config.pose_timeout:
            end = "no fresh pose"
        else:
            d = pose.xyt[2] - rec.start[2]
            turned = rec.pivot.direction * math.atan2(math.sin(d), math.cos(d))
            inside = union_margin(planner.sets, (pose.xyt[0], pose.xyt[1]))
            if turned >= rec.pivot.angle:
                end = f"turned {math.degrees(turned):.0f} deg"
            elif inside < PIVOT_MARGIN:
                end = f"centre {inside:.3f} m from the sets' edge"
            elif now - rec.began > rec.limit:
                end = f"time limit, turned {math.degrees(turned):.0f} deg"
        if not end:
            return rec.pivot.wheels(rec.speed)
        self._recovery = None
        self._stuck_since = self._failing_since = None
        planner.halt()
        self._set(Status.SOLVER_FAILED, f"recovery pivot ended: {end}; solving from rest")
        return None

    # -- wheel commands -------------------------------------------------------------------------

    def command(self, now: float) -> WheelCommand:
        """The wheel command at ``now`` (s), always within the wheel limits: the recovery
        pivot, else the followed trajectory (with its end-of-trajectory stop), else a stop.
        A pose older than ``pose_timeout`` stops the wheels at once."""
        with self._lock:
            rec = self._recovery
            if rec is not None:
                wheels = self._recovery_wheels(now, rec)
                if wheels is not None:
                    self._last_wheels = wheels
                    return WheelCommand(wheels[0], wheels[1])
            pose = self._pose
            tag = self._traj_tag
        planner = self.planner
        stale = pose is None or now - pose.received > self.config.pose_timeout
        if stale or planner.trajectory is None:
            if stale and pose is not None:
                planner.halt()
            self._last_wheels = (0.0, 0.0)
            return WheelCommand(0.0, 0.0)
        assert pose is not None
        late, age = self.config.brake_after, now - pose.received
        if 0.0 < late < age and not planner.stopping:
            planner.brake(now)
            self._set(
                Status.STALE_INPUT,
                f"no robot_pose for {age:.2f} s (brake_after {late:g} s): braking along the "
                "trajectory",
            )

        if planner.ending(now) and self._status[0] is Status.OK:
            self._set(
                Status.SOLVER_FAILED,
                "no new trajectory before the end of the followed one: controlled stop",
            )
        left, right = planner.command(now)
        self._last_wheels = (left, right)
        return WheelCommand(left, right, tag)
