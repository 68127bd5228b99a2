"""The last-line safety filter: limits or stops wheel commands that would bring the robot's disc
too close to an obstacle or the field edge within its braking horizon.

:class:`SafetyFilter` sits between the follower's ``wheel_speeds`` and the bridge. It is an
executive like the others in the core: driven by events (:meth:`SafetyFilter.on_pose`,
:meth:`~SafetyFilter.on_obstacles`, :meth:`~SafetyFilter.on_predicted`,
:meth:`~SafetyFilter.on_command`) and by :meth:`~SafetyFilter.tick`, with the time passed in
(seconds on one clock, the one of the pose stamps); nothing here reads a clock. It uses only the
perceived map, the pose, the robot's disc (:class:`hierplan.world.Robot`) and the motors' ramp,
never the planners' code, so a planner bug cannot hide in it.

**Prediction.** For a command (rim speeds ``l``, ``r``) the robot's motion is predicted from the
newest pose, taken to show the robot up to ``pose_lag`` before its stamp. The motors are
modelled from the filter's own outputs: each output reaches them ``latency`` after it was sent
(the stated upper bound of the whole command path as seen on the filter's clock), and each
wheel ramps toward the output in force at ``deceleration`` (the Qwerk's per-motor ramp,
:func:`motor_deceleration`). From ``stamp - pose_lag`` to ``now + latency`` the wheels follow
that history (the speeds they had then, not the ones estimated for now); then for the hold
they ramp toward the command; then each wheel ramps to rest. The hold is ``hold_time`` or,
when longer, the longest gap between two decisions (commands or re-checks, on the filter's
clock) in the last ``gap_window``: a filter that is not called cannot brake, so a command must
stay safe until the next call, however late that came lately. Any true latency and pose lag
within the bounds give a path no longer along the same speeds' curve, so the bounds are
conservative. Poses follow the exact arcs of :func:`hierplan.kinematics.step` every ``dt``.

**Clearance.** Along the prediction, the disc's clearance to each static obstacle piece
(distance from the centre to the piece, less the robot radius, less the map's
``outline_bound``), to each predicted moving obstacle where it is at the sample's time, and to
the field edges, must stay at least ``safety_distance`` (plus half the largest step between
samples, so nothing is missed between them). A robot already closer than that is not trapped:
a command whose predicted clearance never drops below the clearance it has now (a turn on the
spot, driving away) is allowed. After the filter limited or stopped a command for clearance it
holds ``release`` more until the robot is ``2 release`` beyond the safety distance again: a
noisy pose that shows the robot a little farther away than it is must not let it creep in, one
lucky measurement after another.

**Decision.** A command whose prediction stays clear passes unchanged (the same floats). Else
both wheels are scaled by the largest ``k`` in [0, 1] that keeps the prediction clear (the same
curvature; found by bisection), and ``k`` = 0 is a stop. A zero command always passes. No pose,
a pose older than ``pose_timeout``, no map, NaN or infinite speeds, or more than one publisher
on the command topic stop the robot (a status naming why). Speeds outside the wheel limits are
first scaled into them (keeping the curvature), so no output is ever out of bounds: every
output lies within [``min_wheel_speed``, ``max_wheel_speed``] or is the stop (0, 0).

Not thread-safe: the caller serialises the calls.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hierplan.geometry import ConvexPolygon, PolygonError
from hierplan.kinematics import Pose2D, step
from hierplan.safety.errors import SafetyConfigError
from hierplan.status import Status
from hierplan.terk.motor import DriveConfig, sanitize_wheel_speeds
from hierplan.world import MAP_FRAMES, Robot

__all__ = [
    "DEFAULT_SAFETY_DISTANCE",
    "FilterConfig",
    "FilterOutput",
    "FilterStats",
    "PredictedObstacle",
    "SafetyFilter",
    "motor_deceleration",
]

#: m; the clearance the filter keeps by default: a quarter of the planners' safety margin
#: (:data:`hierplan.world.SAFETY_MARGIN`, 0.02 m), so a plan that keeps its margin never
#: triggers it.
DEFAULT_SAFETY_DISTANCE = 0.005

FloatArray = NDArray[np.float64]

#: m; an obstacle whose excess over the safety distance is surely above this at every sample
#: cannot decide a command (only excesses at or below 0, less a sub-mm step slack, do).
_FAR = 0.01


def motor_deceleration(config: DriveConfig) -> float:
    """The rim acceleration (m/s^2) of a motor ramping at ``config.acceleration`` ticks/s^2
    (16000 ticks/s^2 with the default encoder and wheel: about 0.62 m/s^2)."""
    return float(config.acceleration) / config.ticks_per_metre


@dataclass(frozen=True)
class FilterConfig:
    """The filter's settings (SI units).

    Attributes:
        safety_distance: the clearance (m, >= 0) the disc must keep over the braking horizon.
        latency: an upper bound (s, >= 0) of how long an output takes to reach the motors,
            measured on the filter's clock (its clock's own lag, transport, the bridge, the
            motor controller's cycle); until then the outputs before it stay in force.
        pose_lag: an upper bound (s, >= 0) of how long before its stamp the pose showed the
            robot (a camera rendering or exposing earlier than it stamps).
        hold_time: how long (s, >= 0) a command is assumed to stay in force before braking:
            at least the longest gap between two decisions (the next command or re-check).
        deceleration: each wheel's ramp (m/s^2 of rim speed, > 0), up and down.
        pose_timeout: a pose stamped longer ago than this (s, > 0) stops the robot.
        command_timeout: :meth:`SafetyFilter.tick` re-checks a command this long (s, > 0) after
            it arrived (the bridge's watchdog stops the motors after its own timeout).
        release: after an intervention for clearance, the extra clearance (m, >= 0) commands
            must keep until the robot is twice that beyond the safety distance again (about
            three standard deviations of the pose noise).
        dt: prediction step (s, > 0).
        gap_window: how far back (s, >= 0) the gaps between decisions stretch the hold.
        bisection_steps: halvings of the scale interval (>= 1; 10 resolve 1/1024).

    Raises:
        SafetyConfigError: a value out of range (the message names it).
    """

    safety_distance: float = DEFAULT_SAFETY_DISTANCE
    latency: float = 0.02
    pose_lag: float = 0.0
    hold_time: float = 0.1
    gap_window: float = 2.0
    deceleration: float = field(default_factory=lambda: motor_deceleration(DriveConfig()))
    pose_timeout: float = 0.5
    command_timeout: float = 0.3
    release: float = 0.003
    dt: float = 0.01
    bisection_steps: int = 10

    def __post_init__(self) -> None:
        for name, positive in (
            ("safety_distance", False),
            ("latency", False),
            ("pose_lag", False),
            ("hold_time", False),
            ("gap_window", False),
            ("deceleration", True),
            ("pose_timeout", True),
            ("command_timeout", True),
            ("release", False),
            ("dt", True),
        ):
            v = getattr(self, name)
            ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            if not ok or v < 0 or (positive and v == 0):
                need = "> 0" if positive else ">= 0"
                raise SafetyConfigError(f"{name}: must be a finite number {need}, got {v!r}")
        b = self.bisection_steps
        if isinstance(b, bool) or not isinstance(b, int) or b < 1:
            raise SafetyConfigError(f"bisection_steps: must be an integer >= 1, got {b!r}")


@dataclass(frozen=True)
class PredictedObstacle:
    """A moving obstacle (another robot, a tracked obstacle) as a convex polygon over time.

    ``at(t)`` is where it is at time ``t`` (s, the filter's clock), ``None`` when absent then;
    ``id`` names it in messages.
    """

    id: int
    at: Callable[[float], ConvexPolygon | None]


@dataclass(frozen=True)
class FilterOutput:
    """The filter's answer to one command.

    ``left``/``right``: the rim speeds to send (m/s); ``scale``: 1 when passed unchanged, the
    factor applied when limited, 0 when stopped; ``changed``: the output differs from the input;
    ``kind``: ``clear`` (passed), ``limited``, ``stopped``, or why the command was overridden
    (``non_finite``, ``no_pose``, ``stale_pose``, ``no_map``, ``publishers``, ``clamped``);
    ``status``/``message``: the filter's health for ``planner_status`` (stable text, no numbers
    that change per command).
    """

    left: float
    right: float
    status: Status
    message: str
    scale: float = 1.0
    changed: bool = False
    kind: str = "clear"


@dataclass
class FilterStats:
    """Interventions so far: ``commands`` seen, ``interventions`` (outputs that differ from
    their command, ``by_kind``), ``stops`` among them, ``lost`` (sum over interventions of
    1 - scale: how much speed was taken away) and ``min_scale``."""

    commands: int = 0
    interventions: int = 0
    stops: int = 0
    lost: float = 0.0
    min_scale: float = 1.0
    by_kind: dict[str, int] = field(default_factory=dict)

    def count(self, out: FilterOutput) -> None:
        """Count ``out`` (an output that was sent)."""
        if not out.changed:
            return
        self.interventions += 1
        self.by_kind[out.kind] = self.by_kind.get(out.kind, 0) + 1
        self.stops += out.scale == 0.0
        self.lost += 1.0 - out.scale
        self.min_scale = min(self.min_scale, out.scale)


@dataclass(frozen=True)
class _Piece:
    id: int
    poly: ConvexPolygon
    cx: float
    cy: float
    reach: float  # m, the bounding circle's radius about (cx, cy)


class SafetyFilter:
    """The safety filter of one robot (see the module docstring).

    Args:
        robot: the robot's disc (``radius``), ``wheel_separation`` and wheel limits.
        field_size: (width, height) of the field [0, w] x [0, h] in ``map``, m.
        config: the filter's settings.

    Raises:
        SafetyConfigError: a field size that is not finite and positive.
    """

    def __init__(
        self,
        robot: Robot,
        field_size: tuple[float, float],
        config: FilterConfig | None = None,
    ) -> None:
        w, h = (float(v) for v in field_size)
        if not (math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0):
            raise SafetyConfigError(f"field_size: must be two finite numbers > 0, got {field_size}")
        self.robot = robot
        self.field_size = (w, h)
        self.config = config if config is not None else FilterConfig()
        self._drive = DriveConfig(
            wheel_radius=robot.wheel_radius,
            max_wheel_speed=robot.max_wheel_speed,
            min_wheel_speed=robot.min_wheel_speed,
        )
        self.stats = FilterStats()
        self._pose: tuple[float, float, float] | None = None
        self._pose_stamp = -math.inf
        self._pieces: tuple[_Piece, ...] | None = None
        self._bound = 0.0
        self._moving: tuple[PredictedObstacle, ...] = ()
        self._publishers = 0
        # The motor model: at effect time _base_t the wheels had the rim speeds _base and ramped
        # toward _base_target; _history holds the later outputs (send time, left, right), oldest
        # first. Outputs older than any prediction needs are folded into the base.
        self._base = (0.0, 0.0)
        self._base_t = -math.inf
        self._base_target = (0.0, 0.0)
        self._history: list[tuple[float, float, float]] = []
        self._calls: list[float] = []  # decision times within gap_window, oldest first
        self._hold = self.config.hold_time
        self._last_in: tuple[float, float, float] | None = None  # left, right, arrival time
        self._last_out: FilterOutput | None = None
        self._latched = False  # limited or stopped for clearance, not yet released

    # ----- inputs ---------------------------------------------------------------------------------

    def on_pose(
        self, x: float, y: float, theta: float, stamp: float, frame: str = "map"
    ) -> str | None:
        """The robot's pose (m, rad, in ``frame``) measured at ``stamp`` (s). Returns why it
        was refused (non-finite, or a frame other than ``map``/empty; the previous pose is
        kept), else ``None``. A pose stamped before the newest one is ignored."""
        if frame not in MAP_FRAMES:
            return f"robot_pose: frame {frame!r}, expected 'map'"
        if not all(math.isfinite(v) for v in (x, y, theta, stamp)):
            return f"robot_pose: non-finite pose ({x!r}, {y!r}, {theta!r}) or stamp {stamp!r}"
        if stamp >= self._pose_stamp:
            self._pose, self._pose_stamp = (float(x), float(y), float(theta)), float(stamp)
        return None

    def on_obstacles(
        self,
        polygons: Sequence[ConvexPolygon | ArrayLike],
        ids: Sequence[int] | None = None,
        outline_bound: float = 0.0,
        frame: str = "map",
    ) -> str | None:
        """The perceived map: convex obstacle pieces (polygons or vertex loops, m, ``map``), their ids
        (default 0..n-1) and the bound (m) by which a real obstacle may reach beyond its pieces.

        Returns why the list was refused (a bad polygon or bound, mismatched ids, or an empty
        list while a map is held: an empty list never replaces a map, a frame other than
        ``map``/empty), else ``None``; a refused list changes nothing.
        """
        if frame not in MAP_FRAMES:
            return f"obstacles: frame {frame!r}, expected 'map'"
        if not (math.isfinite(outline_bound) and outline_bound >= 0.0):
            return f"obstacles: outline_bound must be finite and >= 0 m, got {outline_bound!r}"
        ids = list(range(len(polygons))) if ids is None else list(ids)
        if len(ids) != len(polygons):
            return f"obstacles: {len(ids)} ids for {len(polygons)} polygons"
        if not polygons and self._pieces:
            return "obstacles: an empty list does not replace the map"
        pieces = []
        for oid, verts in zip(ids, polygons, strict=True):
            try:
                poly = (
                    verts
                    if isinstance(verts, ConvexPolygon)
                    else ConvexPolygon.from_vertices(verts)
                )
            except PolygonError as exc:
                return f"obstacles: obstacle {oid}: {exc}"
            c = poly.vertices.mean(axis=0)
            reach = float(np.hypot(*(poly.vertices - c).T).max())
            pieces.append(_Piece(int(oid), poly, float(c[0]), float(c[1]), reach))
        self._pieces, self._bound = tuple(pieces), float(outline_bound)
        return None

    def on_predicted(self, obstacles: Sequence[PredictedObstacle]) -> None:
        """Moving obstacles and other robots, each a polygon over time (replaces the last set)."""
        self._moving = tuple(obstacles)

    def on_publishers(self, count: int) -> None:
        """``count`` publishers are matched on the command topic (more than one: stop)."""
        self._publishers = int(count)

    # ----- decisions ------------------------------------------------------------------------------

    def on_command(
        self, left: float, right: float, now: float, publishers: int | None = None
    ) -> FilterOutput:
        """Filter the command (rim speeds, m/s) that arrived at ``now`` (s); ``publishers``: the
        matched publisher count when known. The output is what to send now."""
        if publishers is not None:
            self.on_publishers(publishers)
        self.stats.commands += 1
        self._called(now)
        self._last_in = (left, right, now)
        out = self._decide(left, right, now)
        self._emit(out, now)
        return out

    def tick(self, now: float) -> FilterOutput | None:
        """Re-check the command in force at ``now`` (s) with the newest pose and map: an output
        when it must be lowered now (the pose went stale, an obstacle came into the horizon),
        else ``None``. A command older than ``command_timeout`` is not re-checked (the bridge's
        watchdog owns it), and a re-check never raises a command above its last output."""
        self._called(now)
        last, arrived = self._last_out, self._last_in
        if last is None or arrived is None or (last.left, last.right) == (0.0, 0.0):
            return None
        if now - arrived[2] > self.config.command_timeout:
            return None
        out = self._decide(arrived[0], arrived[1], now)
        if out.scale >= last.scale:
            return None
        self._emit(out, now)
        return out

    @property
    def status(self) -> tuple[Status, str]:
        """The filter's health now: that of the last output, or of its inputs before any."""
        if self._last_out is not None:
            return self._last_out.status, self._last_out.message
        if self._pose is None:
            return Status.NO_POSE, "no robot_pose yet"
        if self._pieces is None:
            return Status.NO_PLAN, "no obstacle map yet"
        return Status.OK, "waiting for wheel_speeds"

    def _called(self, now: float) -> None:
        """Record a decision at ``now`` and set the hold from the recent gaps."""
        calls = self._calls
        calls.append(now)
        while len(calls) > 2 and calls[1] < now - self.config.gap_window:
            calls.pop(0)
        gaps = [b - a for a, b in itertools.pairwise(calls)]
        self._hold = max([self.config.hold_time, *gaps])

    def _emit(self, out: FilterOutput, now: float) -> None:
        self._history.append((now, out.left, out.right))
        self._fold(now)
        self._last_out = out
        self.stats.count(out)

    def _fold(self, now: float) -> None:
        """Fold outputs whose effect lies before any pose a prediction at ``now`` can start from
        (older than ``pose_timeout + pose_lag``, one kept in force) into the base state."""
        cfg = self.config
        horizon = now - cfg.pose_timeout - cfg.pose_lag - cfg.latency - 1.0
        while len(self._history) > 1 and self._history[1][0] < horizon:
            t, left, right = self._history.pop(0)
            self._base = self._ramp(self._base, self._base_target, t + cfg.latency - self._base_t)
            self._base_t, self._base_target = t + cfg.latency, (left, right)

    def _ramp(
        self, v: tuple[float, float], target: tuple[float, float], span: float
    ) -> tuple[float, float]:
        """Rim speeds ``v`` after ramping ``span`` s toward ``target`` (no motion before the
        first output: an infinite span from the initial state reaches its target)."""
        if not math.isfinite(span):
            return target
        dv = self.config.deceleration * max(span, 0.0)
        return (
            v[0] + min(max(target[0] - v[0], -dv), dv),
            v[1] + min(max(target[1] - v[1], -dv), dv),
        )

    def _motor_at(self, t: float) -> tuple[tuple[float, float], tuple[float, float], int]:
        """The modelled motors at effect time ``t`` (s): rim speeds, the target in force and
        the index in the history of the first output that takes effect after ``t``."""
        lat = self.config.latency
        v, target, since = self._base, self._base_target, self._base_t
        k = 0
        while k < len(self._history) and self._history[k][0] + lat <= t:
            sent, left, right = self._history[k]
            v = self._ramp(v, target, sent + lat - since)
            target, since = (left, right), sent + lat
            k += 1
        return self._ramp(v, target, t - since), target, k

    def motor_speeds(self, t: float) -> tuple[float, float]:
        """The modelled rim speeds (m/s) of the motors at ``t`` (s): the outputs so far, each
        in force from ``latency`` after it was sent, ramped at ``deceleration``."""
        return self._motor_at(t)[0]

    def _health(self, now: float) -> tuple[Status, str, str]:
        """Status, message and kind of the inputs (OK when a command can be checked)."""
        if self._publishers > 1:
            return (
                Status.INVALID_INPUT,
                f"{self._publishers} publishers on wheel_speeds, one commander allowed: stopped",
                "publishers",
            )
        if self._pose is None:
            return Status.NO_POSE, "no robot_pose yet: stopped", "no_pose"
        if now - self._pose_stamp > self.config.pose_timeout:
            return (
                Status.STALE_INPUT,
                f"robot_pose older than {self.config.pose_timeout:g} s: stopped",
                "stale_pose",
            )
        if self._pieces is None:
            return Status.NO_PLAN, "no obstacle map yet: stopped", "no_map"
        return Status.OK, "", ""

    def _decide(self, left: float, right: float, now: float) -> FilterOutput:
        if not (math.isfinite(left) and math.isfinite(right)):
            return FilterOutput(
                0.0,
                0.0,
                Status.INVALID_INPUT,
                "refused non-finite wheel_speeds: stopped",
                0.0,
                True,
                "non_finite",
            )
        status, message, kind = self._health(now)
        if left == 0.0 and right == 0.0:
            return FilterOutput(left, right, status, message or "clear")
        if status is not Status.OK:
            return FilterOutput(0.0, 0.0, status, message, 0.0, True, kind)
        if self._latched and self._start_excess() >= 2.0 * self.config.release:
            self._latched = False
        clean = sanitize_wheel_speeds(left, right, self._drive)
        cl, cr = clean.left, clean.right
        ok, _ = self._check(cl, cr, now)
        if ok:
            if not clean.problems:
                return FilterOutput(left, right, Status.OK, "clear")
            return FilterOutput(
                cl, cr, Status.INVALID_INPUT, "clamped wheel_speeds to the limits", 1.0, True,
                "clamped",
            )  # fmt: skip
        lo, hi = 0.0, 1.0
        zero_ok, why = self._check(0.0, 0.0, now)
        if zero_ok:
            for _ in range(self.config.bisection_steps):
                mid = 0.5 * (lo + hi)
                if self._check(mid * cl, mid * cr, now)[0]:
                    lo = mid
                else:
                    hi = mid
        _, why = self._check(hi * cl, hi * cr, now)
        self._latched = True
        if lo == 0.0:
            return FilterOutput(
                0.0, 0.0, Status.INVALID_INPUT, f"stopped: {why}", 0.0, True, "stopped"
            )
        return FilterOutput(
            lo * cl, lo * cr, Status.INVALID_INPUT, f"limited: {why}", lo, True, "limited"
        )

    # ----- prediction and clearance ---------------------------------------------------------------

    def predict(self, left: float, right: float, now: float) -> tuple[FloatArray, FloatArray]:
        """The predicted motion for the command (m/s) sent at ``now`` (s), from the newest pose:
        sample times (s, from the pose's stamp) and centre positions (k x 2, m, ``map``), the
        pose itself first. Empty without a pose."""
        if self._pose is None:
            return np.zeros(0), np.zeros((0, 2))
        cfg = self.config
        x, y, th = self._pose
        pose = Pose2D(x, y, th)
        sep = self.robot.wheel_separation
        acc = cfg.deceleration
        start = self._pose_stamp - cfg.pose_lag
        times = [start]
        pts = [(x, y)]
        (vl, vr), target, k = self._motor_at(start)

        def run(duration: float, tl: float, tr: float) -> None:
            nonlocal pose, vl, vr
            if duration <= 0.0:
                return
            n = max(1, math.ceil(duration / cfg.dt - 1e-9))
            h = duration / n
            dv = acc * h
            for _ in range(n):
                nl = vl + min(max(tl - vl, -dv), dv)
                nr = vr + min(max(tr - vr, -dv), dv)
                pose = step(pose, 0.5 * (vl + nl), 0.5 * (vr + nr), sep, h)
                vl, vr = nl, nr
                times.append(times[-1] + h)
                pts.append((pose.x, pose.y))

        # What the motors did since the pose was measured and do until this command reaches
        # them: the outputs sent so far, each from its own effect time on.
        end = max(now, self._pose_stamp) + cfg.latency
        t = start
        for sent, hl, hr in self._history[k:]:
            effect = min(sent + cfg.latency, end)
            run(effect - t, *target)
            t, target = max(t, effect), (hl, hr)
        run(end - t, *target)
        run(self._hold, left, right)
        run(max(abs(vl), abs(vr)) / acc, 0.0, 0.0)
        return np.asarray(times), np.asarray(pts, dtype=np.float64)

    def _check(self, left: float, right: float, now: float) -> tuple[bool, str]:
        """Whether the prediction of the command keeps clear (see the module docstring), and
        the nearest thing with the time (s from now) it comes closest."""
        times, pts = self.predict(left, right, now)
        excess, names = self._excess(times, pts)
        start = float(excess[0])
        ahead = excess[1:]
        steps = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
        slack = 0.5 * float(steps.max()) if steps.size else 0.0
        # A sample is fine when it keeps the safety distance (with the slack for what may lie
        # between samples), or when it is no closer than the robot is now.
        floor = self.config.release if self._latched else 0.0
        bad = (ahead - slack < floor) & (ahead < start - 1e-9)
        if not bad.any():
            return True, ""
        worst = int(np.argmin(np.where(bad, ahead, np.inf)))
        when = float(times[worst + 1]) - now
        what = names[worst + 1]
        d = self.config.safety_distance
        return False, f"{what} within the safety distance {d:g} m in {max(when, 0.0):.2f} s"

    def _start_excess(self) -> float:
        """The excess (m) over the safety distance at the newest pose (see :meth:`_excess`)."""
        if self._pose is None:
            return -math.inf
        pts = np.array([self._pose[:2]], dtype=np.float64)
        return float(self._excess(np.array([self._pose_stamp]), pts)[0][0])

    def _excess(self, times: FloatArray, pts: FloatArray) -> tuple[FloatArray, list[str]]:
        """Per sample, the least of (clearance - safety distance) over every obstacle and the
        field edges (m), and what gives it."""
        r = self.robot.radius
        d = self.config.safety_distance
        w, h = self.field_size
        edge = np.minimum(
            np.minimum(pts[:, 0], w - pts[:, 0]), np.minimum(pts[:, 1], h - pts[:, 1])
        )
        best = edge - r - d
        names = ["the field edge"] * len(pts)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        mid = 0.5 * (lo + hi)
        span = 0.5 * float(np.hypot(*(hi - lo)))
        bound = self._bound
        for p in self._pieces or ():
            # A lower bound of this piece's excess at every sample; only excesses near or below
            # 0 decide (see _check), so a piece clearly beyond that is skipped.
            if math.hypot(p.cx - mid[0], p.cy - mid[1]) - p.reach - span - r - bound - d > _FAR:
                continue
            ex = -p.poly.margins(pts) - r - bound - d
            better = ex < best
            if better.any():
                best = np.where(better, ex, best)
                for j in np.flatnonzero(better).tolist():
                    names[j] = f"obstacle {p.id}"
        for m in self._moving:
            for k, t in enumerate(times):
                poly = m.at(float(t))
                if poly is None:
                    continue
                ex_k = -poly.margin(pts[k]) - r - d
                if ex_k < best[k]:
                    best[k] = ex_k
                    names[k] = f"moving obstacle {m.id}"
        return best, names
