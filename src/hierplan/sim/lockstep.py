"""The lockstep whole-stack simulator: the node graph's executives in one process, no DDS.

One discrete-event loop on simulated time drives the same objects the nodes drive:

- the robot physics of the Qwerk emulator (:class:`~hierplan.terk.physics.QwerkModel`: motor
  ramps, exact-arc kinematics, contact stops the robot) behind the bridge's command path
  (:func:`~hierplan.terk.motor.sanitize_wheel_speeds`, :func:`~hierplan.terk.motor.speed_command`);
- the camera at ``camera_rate`` (30 Hz): with ``camera=True`` a frame is rendered
  (:class:`~hierplan.vision.render.Renderer`, webcam-like noise and blur) and localised by the
  localiser's executive (:class:`~hierplan.vision.executive.LocaliserExecutive`), which also
  publishes the obstacle map as the node does; without it the pose is the ground truth plus
  Gaussian noise (``pose_noise``) and the map is the world's obstacles present at t = 0, where
  they are then (:meth:`~hierplan.world.World.at`), handed over once: the planners treat every
  obstacle as static, so with ground truth they never learn that one moved or appeared;
- moving obstacles (:mod:`hierplan.motion`) on simulated time: the physics collides the robot
  with them where they are at its time, the camera renders them at the frame's time, and the
  clearance of each sample is measured against them at the sample's time;
- the global executive (:class:`~hierplan.planning.executive.GlobalExecutive`, ``known`` or
  ``unknown`` planner) and the mid-level follower (:class:`~hierplan.trajectory.Follower`),
  with the node defaults;
- the scenario's tuning of the planners from :func:`hierplan.runtime.graph.scenario_params`,
  the same as the node graph's;
- the follower's wheel commands at ``control_rate`` (50 Hz), its period ticks every ``dT``;
- with ``safety_filter`` (default), the last-line safety filter
  (:class:`~hierplan.safety.SafetyFilter`, the ``safety_filter`` node's executive) between the
  follower's commands and the bridge's path, fed the same poses (with their stamps) and map as
  the planners; its interventions are counted in the run (``filter_interventions``);
- with ``adversary``, a deliberately bad command stream replaces the follower's (``ahead``: both
  wheels at full speed; ``toward``: steering at the nearest obstacle; ``random``: random wheel
  pairs within the limits held 0.5 s each, seeded), to test that the filter prevents contact.

Latency model (modelled, never measured, so a run is deterministic for its seed): a pose
reaches the planners ``pose_latency`` after the frame's stamp (render, transport, localise);
a solve's result takes effect ``solve_latency`` after the pose that started it, and poses
arriving meanwhile wait for the solver (the newest one is taken when it is free), as in the
node's solver thread. Messages between executives are delivered at once.

A run ends at the goal (robot at rest within tolerance), on contact (``collision``), when the
robot has stood still for ``stall_time`` without reaching the goal (``stopped``, with the
executives' statuses as the reason), at ``t_max`` (``timeout``), or when the state stops being
finite (``diverged``).
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import hierplan.grid  # noqa: F401 -- registers the "unknown" planner
from hierplan.planning.executive import GlobalExecutive, GlobalExecutiveConfig, GlobalOutput
from hierplan.runtime.graph import scenario_params
from hierplan.safety import FilterConfig, SafetyFilter
from hierplan.status import Status
from hierplan.terk.motor import DriveConfig, sanitize_wheel_speeds, speed_command
from hierplan.terk.physics import QwerkModel
from hierplan.trajectory import Follower, FollowerConfig, RHCConfig, Trigger
from hierplan.trajectory.ocp import OCPConfig
from hierplan.trajectory.simulate import Sample, min_clearance
from hierplan.world import SAFETY_MARGIN, World

__all__ = ["SimConfig", "SimRun", "SimSample", "simulate_world", "warm_up"]


@dataclass(frozen=True)
class SimConfig:
    """One simulation's settings (SI units).

    Attributes:
        unknown: the unknown-map scenario (grid planner with a sensor horizon).
        seed: seeds every random draw (pose noise, camera noise, wheel noise).
        camera: render and localise every frame (else ground truth plus noise).
        t_max: simulated-time limit, s (``None``: 3x the straight-line time plus 60 s).
        safety_margin: added to the robot radius by the planners, m.
        camera_rate, control_rate, physics_rate: Hz.
        pose_latency: frame stamp -> pose at the planners, s.
        solve_latency: pose -> the solve's result in force, s.
        pose_noise: standard deviations of the ground-truth pose noise (m, rad).
        wheel_noise: standard deviation of each turning wheel's speed noise, m/s.
        stall_time: at rest this long, away from the goal: the run ends ``stopped``, s.
        safety_filter: run the safety filter between the follower and the bridge's path.
        filter_config: its settings (``None``: the defaults, as the node's).
        adversary: ``""`` (the follower drives), or a bad command stream that replaces the
            follower's: ``ahead``, ``toward`` or ``random`` (see the module docstring).
    """

    unknown: bool = False
    seed: int = 0
    camera: bool = False
    t_max: float | None = None
    safety_margin: float = SAFETY_MARGIN
    camera_rate: float = 30.0
    control_rate: float = 50.0
    physics_rate: float = 100.0
    pose_latency: float = 0.010
    solve_latency: float = 0.005
    pose_noise: tuple[float, float] = (0.001, math.radians(0.3))
    wheel_noise: float = 0.0
    stall_time: float = 20.0
    safety_filter: bool = True
    filter_config: FilterConfig | None = None
    adversary: str = ""

    def __post_init__(self) -> None:
        if self.adversary not in ADVERSARIES:
            raise ValueError(f"adversary: one of {sorted(ADVERSARIES)}, got {self.adversary!r}")


#: The bad command streams of :attr:`SimConfig.adversary` ("" is none).
ADVERSARIES = frozenset({"", "ahead", "toward", "random"})


#: Ground truth at one control tick: time (s), pose (m, rad), wheel command (m/s).
SimSample = Sample


@dataclass
class SimRun:
    """One simulation's outcome (see the module docstring for ``outcome``)."""

    world: str
    outcome: str = "timeout"
    reason: str = ""
    collision: bool = False
    min_clearance: float = math.inf
    time_to_goal: float | None = None
    wheel_violations: int = 0
    sim_time: float = 0.0
    wall_time: float = 0.0
    samples: list[SimSample] = field(default_factory=list)
    solve_ms: list[float] = field(default_factory=list)
    replans: int = 0
    replan_requests: int = 0
    statuses: dict[str, str] = field(default_factory=dict)
    #: The last plan the follower got: feasible sets (vertex lists) and waypoints, m.
    feasible_sets: list[list[list[float]]] = field(default_factory=list)
    waypoints: list[list[float]] = field(default_factory=list)
    #: Whether the safety filter ran; commands it changed (every kind), of them stops, the
    #: least scale it applied, and the count per kind (:class:`~hierplan.safety.FilterStats`).
    safety_filter: bool = False
    filter_interventions: int = 0
    filter_stops: int = 0
    filter_min_scale: float = 1.0
    filter_kinds: dict[str, int] = field(default_factory=dict)
    #: With the camera and moving obstacles: the localiser's tracker against the truth, per
    #: frame and moving obstacle, |estimated - true velocity| (m/s; p50, p95; None: no
    #: sample), and frames in which a never-moving obstacle's track was called moving.
    track_velocity_error: tuple[float, float] | None = None
    track_false_moving: int = 0

    @property
    def reached_goal(self) -> bool:
        """Whether the robot came to rest at the goal."""
        return self.outcome == "goal"

    def to_record(self) -> dict[str, Any]:
        """The run as JSON: the schema of ``./hierplan trajectory --json`` (``status``,
        ``reached_goal``, ``samples``, ``solve_ms``, ``min_clearance``) plus ``outcome``,
        ``reason`` and the run's counters."""
        return {
            "status": "ok" if self.reached_goal else "failed",
            "reached_goal": self.reached_goal,
            "outcome": self.outcome,
            "reason": self.reason,
            "world": self.world,
            "collision": self.collision,
            "min_clearance": self.min_clearance,
            "time_to_goal": self.time_to_goal,
            "wheel_violations": self.wheel_violations,
            "sim_time": round(self.sim_time, 6),
            "wall_time": round(self.wall_time, 3),
            "replans": self.replans,
            "replan_requests": self.replan_requests,
            "statuses": dict(self.statuses),
            "samples": [s.to_json() for s in self.samples],
            "solve_ms": [round(v, 4) for v in self.solve_ms],
            "feasible_sets": self.feasible_sets,
            "waypoints": self.waypoints,
            "safety_filter": self.safety_filter,
            "filter_interventions": self.filter_interventions,
            "filter_stops": self.filter_stops,
            "filter_min_scale": self.filter_min_scale,
            "filter_kinds": dict(self.filter_kinds),
            "track_velocity_error": self.track_velocity_error,
            "track_false_moving": self.track_false_moving,
        }


# Event kinds, in the order they run at the same instant.
_PHYS, _CAMERA, _POSE, _SOLVE, _PERIOD, _CONTROL = range(6)


class _Stack:
    """The executives of one robot's graph and the plumbing between them."""

    def __init__(self, world: World, cfg: SimConfig) -> None:
        self.world = world
        self.cfg = cfg
        r = world.robot
        tuning = scenario_params(world, cfg.unknown)
        planner_options: dict[str, Any] = dict(tuning["global_planner"])
        rules = dict(tuning["rhc_planner"])
        horizon = float(rules.pop("horizon"))
        self.global_exec = GlobalExecutive(
            "unknown" if cfg.unknown else "known",
            GlobalExecutiveConfig(),
            field_size=world.field_size,
            robot=r,
            safety_margin=cfg.safety_margin,
            goal=world.goal,
            planner_options=planner_options,
        )
        rhc = RHCConfig(ocp=OCPConfig(horizon=horizon))
        self.follower = Follower(r, FollowerConfig(rhc=rhc, **rules))
        self.drive = DriveConfig(
            wheel_radius=r.wheel_radius,
            max_wheel_speed=r.max_wheel_speed,
            min_wheel_speed=r.min_wheel_speed,
        )
        self.model = QwerkModel(world, self.drive, wheel_noise=cfg.wheel_noise, seed=cfg.seed)
        self.filter = (
            SafetyFilter(r, world.field_size, cfg.filter_config) if cfg.safety_filter else None
        )
        self.replans = 0
        self.requests = 0
        self.global_status = ("", "")
        self.last_plan: Any = None
        self.bad: tuple[float, float, float] | None = None  # the random adversary: until, l, r

    def deliver(self, out: GlobalOutput) -> None:
        """A global output: its plan to the follower, its status to the record."""
        if out.status is not None:
            self.global_status = (out.status.name, out.message)
        plan = out.plan
        if plan is None:
            return
        self.replans += 1
        self.last_plan = plan
        self.follower.on_plan(plan.feasible_sets, plan.waypoints, out.plan_id, reachable=plan.ok)


def warm_up(world: World, config: SimConfig | None = None) -> None:
    """Build now, in this process, the solver structures that runs like ``world`` with
    ``config`` use (seconds of CPU; they are shared by every run of the process with the same
    robot and solver settings): a sweep calls it before forking its workers."""
    _Stack(world, config or SimConfig()).follower.warm_up()


def simulate_world(world: World, config: SimConfig | None = None) -> SimRun:
    """Run the whole stack on ``world`` from its start to its goal (see the module docstring).

    Never raises for what happens in the run: an exception inside an executive ends it as
    ``error`` with the exception named; a non-finite state as ``diverged``.
    """
    cfg = config or SimConfig()
    wall0 = time.perf_counter()
    run = SimRun(world=world.name)
    try:
        _run(world, cfg, run)
    except Exception as exc:
        run.outcome, run.reason = "error", f"{type(exc).__name__}: {exc}"
    run.wall_time = time.perf_counter() - wall0
    if run.samples:
        xy = np.array([(s.x, s.y) for s in run.samples])
        times = [s.t for s in run.samples]
        run.min_clearance = float(min_clearance(world, xy, times)) - world.robot.radius
    return run


def _run(world: World, cfg: SimConfig, run: SimRun) -> None:
    rng = np.random.default_rng(cfg.seed)
    stack = _Stack(world, cfg)
    follower, gex, model = stack.follower, stack.global_exec, stack.model
    r = world.robot
    camera = _Camera(world, cfg, rng) if cfg.camera else None
    if camera is None:
        known = world.at(0.0)
        stack.deliver(gex.on_obstacles(list(known.obstacles), list(known.obstacle_ids), 0.0))
        if stack.filter is not None:
            stack.filter.on_obstacles(list(known.obstacles), list(known.obstacle_ids))
    straight = math.dist(world.start[:2], world.goal)
    t_max = cfg.t_max if cfg.t_max is not None else 3.0 * straight / r.max_wheel_speed + 60.0
    period = follower.config.rhc.period
    events: list[tuple[float, int, int, Any]] = []
    seq = 0

    def push(t: float, kind: int, data: Any = None) -> None:
        nonlocal seq
        seq += 1
        heapq.heappush(events, (t, kind, seq, data))

    push(0.0, _CAMERA)
    push(0.0, _CONTROL)
    push(0.0, _PERIOD)
    push(0.0, _PHYS)
    solver_busy = False
    wake: set[Trigger] = set()
    cmd = (0.0, 0.0)
    still_since: float | None = 0.0
    dt_phys = 1.0 / cfg.physics_rate

    def wake_solver(now: float, trigger: Trigger) -> None:
        nonlocal solver_busy
        if cfg.adversary:
            return  # the adversary drives: the follower's solves would change nothing
        wake.add(trigger)
        if not solver_busy:
            solver_busy = True
            push(now + cfg.solve_latency, _SOLVE)

    while events:
        t, kind, _, data = heapq.heappop(events)
        if t > t_max:
            run.outcome = "timeout"
            run.reason = f"time limit {t_max:.0f} s before the goal; {_statuses(stack)}"
            break
        run.sim_time = t
        if kind == _PHYS:
            step = model.advance(dt_phys)
            p = step.pose
            if not all(math.isfinite(v) for v in (p.x, p.y, p.theta)):
                run.outcome, run.reason = "diverged", f"non-finite pose at t = {t:.2f} s"
                break
            if step.collision is not None:
                run.collision = True
                run.outcome, run.reason = "collision", step.collision
                run.samples.append(SimSample(t, p.x, p.y, p.theta, *cmd))
                break
            moving = abs(step.left) + abs(step.right) > 1e-4
            if moving:
                still_since = None
            elif still_since is None:
                still_since = t
            if follower.goal_reached and not moving:
                run.outcome, run.time_to_goal = "goal", t
                break
            if still_since is not None and t - still_since >= cfg.stall_time:
                run.outcome = "stopped"
                run.reason = f"at rest for {cfg.stall_time:.0f} s away from the goal; " + _statuses(
                    stack
                )
                break
            push(t + dt_phys, _PHYS)
        elif kind == _CAMERA:
            truth = model.pose
            pose, obstacles = (
                camera.frame((truth.x, truth.y, truth.theta), t)
                if camera is not None
                else (_noisy(rng, cfg, (truth.x, truth.y, truth.theta)), None)
            )
            if obstacles is not None:
                push(t + cfg.pose_latency, _POSE, (None, obstacles))
            if pose is not None:
                push(t + cfg.pose_latency, _POSE, (pose, t))
            push(t + 1.0 / cfg.camera_rate, _CAMERA)
        elif kind == _POSE:
            pose, extra = data
            if pose is None:
                polys, ids, bound = extra
                stack.deliver(gex.on_obstacles(polys, ids, t, outline_bound=bound))
                if stack.filter is not None:
                    stack.filter.on_obstacles(polys, ids, outline_bound=bound)
                continue
            stack.deliver(gex.on_pose(pose, t))
            if stack.filter is not None:
                stack.filter.on_pose(pose[0], pose[1], pose[2], extra)
            if follower.on_pose(pose, stamp=extra, now=t):
                wake_solver(t, Trigger.POSE)
        elif kind == _PERIOD:
            wake_solver(t, Trigger.PERIOD)
            push(t + period, _PERIOD)
        elif kind == _SOLVE:
            triggers, wake = wake, set()
            for trigger in (Trigger.POSE, Trigger.PERIOD):
                if trigger not in triggers:
                    continue
                out = follower.tick(t, trigger)
                if out.report is not None and out.report.solve_ms > 0:
                    run.solve_ms.append(out.report.solve_ms)
                if out.command is not None and not cfg.adversary:
                    cmd = _send(stack, run, out.command.left, out.command.right, t)
                if out.replan is not None:
                    stack.requests += 1
                    stack.deliver(gex.on_replan_request("/rhc_planner", out.replan.reason, t))
            solver_busy = False
            if wake:
                solver_busy = True
                push(t + cfg.solve_latency, _SOLVE)
        elif kind == _CONTROL:
            c = follower.command(t)
            wheels = (c.left, c.right) if not cfg.adversary else _adversary(stack, t, rng)
            cmd = _send(stack, run, *wheels, t)
            p = model.pose
            run.samples.append(SimSample(t, p.x, p.y, p.theta, *cmd))
            push(t + 1.0 / cfg.control_rate, _CONTROL)
    run.replans, run.replan_requests = stack.replans, stack.requests
    if stack.last_plan is not None:
        run.feasible_sets = [s.vertices.round(6).tolist() for s in stack.last_plan.feasible_sets]
        run.waypoints = np.asarray(stack.last_plan.waypoints).round(6).tolist()
    run.statuses = {"rhc_planner": "{}: {}".format(*_pair(follower.status)),
                    "global_planner": "{}: {}".format(*stack.global_status)}  # fmt: skip
    if stack.filter is not None:
        stats = stack.filter.stats
        run.safety_filter = True
        run.filter_interventions, run.filter_stops = stats.interventions, stats.stops
        run.filter_min_scale, run.filter_kinds = stats.min_scale, dict(stats.by_kind)
        run.statuses["safety_filter"] = "{}: {}".format(*_pair(stack.filter.status))
    if camera is not None:
        errors = camera.velocity_errors
        if errors:
            run.track_velocity_error = (
                float(np.percentile(errors, 50)),
                float(np.percentile(errors, 95)),
            )
        run.track_false_moving = camera.false_moving


def _pair(status: tuple[Status, str]) -> tuple[str, str]:
    return status[0].name, status[1]


def _statuses(stack: _Stack) -> str:
    code, why = stack.follower.status
    g_code, g_why = stack.global_status
    return f"rhc_planner {code.name}: {why}; global_planner {g_code}: {g_why}"


def _send(stack: _Stack, run: SimRun, left: float, right: float, now: float) -> tuple[float, float]:
    """Count a command outside the limits, the safety filter when on, then the bridge's path:
    sanitise, send over 'Ice'. Returns the rim speeds sent (m/s)."""
    r = stack.world.robot
    if (left, right) != (0.0, 0.0) and not all(
        math.isfinite(v) and r.min_wheel_speed - 1e-9 <= v <= r.max_wheel_speed + 1e-9
        for v in (left, right)
    ):
        run.wheel_violations += 1
    if stack.filter is not None:
        out = stack.filter.on_command(left, right, now)
        left, right = out.left, out.right
    safe = sanitize_wheel_speeds(left, right, stack.drive)
    stack.model.apply(speed_command(stack.drive, safe.left, safe.right))
    return safe.left, safe.right


def _adversary(stack: _Stack, t: float, rng: np.random.Generator) -> tuple[float, float]:
    """The bad command of ``stack.cfg.adversary`` at ``t`` (s), from the ground-truth pose."""
    r = stack.world.robot
    vmax = r.max_wheel_speed
    kind = stack.cfg.adversary
    if kind == "ahead":
        return vmax, vmax
    if kind == "random":
        if stack.bad is None or t >= stack.bad[0]:
            pair = rng.uniform(r.min_wheel_speed, vmax, 2)
            stack.bad = (t + 0.5, float(pair[0]), float(pair[1]))
        return stack.bad[1], stack.bad[2]
    # "toward": a proportional heading controller at full speed on the nearest obstacle.
    p = stack.model.pose
    field_now = stack.world.at(t)
    if not field_now.obstacles:
        return vmax, vmax
    c = min(
        (poly.vertices.mean(axis=0) for poly in field_now.obstacles),
        key=lambda v: math.hypot(v[0] - p.x, v[1] - p.y),
    )
    err = math.atan2(c[1] - p.y, c[0] - p.x) - p.theta
    err = math.atan2(math.sin(err), math.cos(err))
    turn = max(-1.0, min(1.0, 2.0 * err)) * vmax
    return min(vmax, vmax - turn), min(vmax, vmax + turn)


def _noisy(
    rng: np.random.Generator, cfg: SimConfig, pose: tuple[float, float, float]
) -> tuple[float, float, float]:
    s_xy, s_th = cfg.pose_noise
    n = rng.normal(0.0, 1.0, 3)
    return pose[0] + s_xy * n[0], pose[1] + s_xy * n[1], pose[2] + s_th * n[2]


class _Camera:
    """The rendered camera and the localiser's executive, as the graph runs them."""

    def __init__(self, world: World, cfg: SimConfig, rng: np.random.Generator) -> None:
        from hierplan.vision import Localiser, MarkerSpec, Renderer, RenderOptions
        from hierplan.vision.calibration import default_calibration
        from hierplan.vision.executive import LocaliserExecutive

        cal = default_calibration(world.field_size, 320, 240, 0.0)
        markers = MarkerSpec()
        self.renderer = Renderer(world, cal, RenderOptions(noise=2.0, blur=0.7), markers)
        self.executive = LocaliserExecutive(Localiser(cal, markers, track=True))
        self.rng = rng
        self.world = world
        #: The tracker against the truth (see :attr:`SimRun.track_velocity_error`).
        self.velocity_errors: list[float] = []
        self.false_moving = 0

    def frame(
        self, truth: tuple[float, float, float], now: float
    ) -> tuple[tuple[float, float, float] | None, tuple[list[Any], list[int], float] | None]:
        out = self.executive.on_frame(self.renderer.render(truth, self.rng, now), now, stamp=now)
        if out.tracks is not None and self.world.motions:
            self._score(out.tracks, now)
        pose = None if out.pose is None else (out.pose.x, out.pose.y, out.pose.theta)
        obstacles = None
        if out.obstacles is not None:
            polys = [o.polygon for o in out.obstacles]
            # The bound the localiser node publishes with them (ObstacleArray.outline_bound).
            obstacles = (polys, [o.id for o in out.obstacles], self.executive.outline_bound)
        return pose, obstacles

    def _score(self, tracks: list[Any], now: float) -> None:
        """Each obstacle present at ``now`` against the track nearest its centroid (5 cm)."""
        h = 1e-3
        later = dict(self.world.obstacles_at(now + h))
        moving = self.world.moving_ids
        for oid, poly in self.world.obstacles_at(now):
            c = poly.centroid
            near = [t for t in tracks if math.dist(t.position, c) < 0.05]
            if not near:
                continue
            track = min(near, key=lambda t: math.dist(t.position, c))
            if oid not in moving:
                self.false_moving += int(track.moving)
                continue
            shift = later[oid].centroid - c
            velocity = shift / h
            if float(np.hypot(*velocity)) > 0.0:  # a waypoint mover may be at rest
                self.velocity_errors.append(math.dist(track.velocity, velocity))
