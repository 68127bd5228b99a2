"""Node ``qwerk_emulator``: a simulated Qwerk serving ``TeRK::MotorController`` over ZeroC Ice.

The Ice adapter listens on ``tcp -h <host> -p <port>`` (default 127.0.0.1:10101) with the
object identity ``identity``. Each received MotorCommand sets the motor targets of
:class:`hierplan.terk.QwerkModel`, which ramps each motor at the commanded acceleration and moves
the robot by the TeRK kinematics (paper Eqs. 6-8) with optional wheel noise and slip, starting at
the world's start pose. A command out of range for the configured limits is not applied and is
reported as INVALID_INPUT. A step that would make the robot disc touch an obstacle or the field
edge is not taken: the motors stop and COLLISION is reported. Moving obstacles of the world
(:mod:`hierplan.motion`) move on the physics time (world time 0 at the physics start), so they
keep pace with ``time_scale``; one that runs into the robot is a COLLISION too.

Stopping without a commander: the motors are switched off when the Ice connection that sent the
latest command closes (its client exited or was killed, or it was silent for the Ice ACM
timeout; CONNECTION_LOST), and when no command arrived for ``motor_timeout`` s, the emulated
firmware watchdog (STALE_INPUT).

Time: messages are stamped with the physics time, which starts at the wall time of start. With
``time_scale`` = 1 the physics runs at wall-clock speed (a late loop catches up in batches). Otherwise the emulator owns simulated time: it publishes ``/clock`` advancing
``time_scale`` times as fast as the wall clock (the other nodes run with ``use_sim_time:=true``)
and stamps its messages with that time.

Publishes: ``ground_truth_pose`` (PoseStamped, frame map, ``rate`` Hz of simulated time),
``applied_wheel_speeds`` (WheelSpeeds: the motors' actual rim speeds), ``planner_status``,
``world_epoch`` (builtin_interfaces/Time, latched: the stamp of world time 0, so the sim camera
draws a moving obstacle at ``stamp - epoch``), ``/clock`` (only when ``time_scale`` != 1). With ``command_log`` set, every received command is
appended to that file as one JSON line (receipt wall time, fields, problems found).
"""

from __future__ import annotations

import contextlib
import json
import math
import threading
import time
from pathlib import Path
from typing import IO, Any

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from hierplan.errors import HierplanError
from hierplan.ros.convert import pose_stamped
from hierplan.ros.node import StatusPublisher, run_node
from hierplan.ros.qos import LATCHED, POSE
from hierplan.terk import (
    DEFAULT_ACCELERATION,
    DEFAULT_IDENTITY,
    DEFAULT_MOTOR_TIMEOUT,
    DEFAULT_PORT,
    DEFAULT_TICKS_PER_REVOLUTION,
    DriveConfig,
    MotorCommandData,
    MotorServer,
    QwerkModel,
    command_problems,
)
from hierplan.world import load_world
from hierplan_msgs.msg import PlannerStatus, WheelSpeeds

__all__ = ["QwerkEmulator", "main"]

_READ_ONLY = "read at start"


def _stamp(seconds: float) -> TimeMsg:
    sec = math.floor(seconds)
    return TimeMsg(sec=int(sec), nanosec=min(int((seconds - sec) * 1e9), 999_999_999))


class QwerkEmulator(Node):
    """The Qwerk emulator node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("qwerk_emulator")
        d = ParameterDescriptor

        def ro(text: str, **kw: Any) -> ParameterDescriptor:
            return d(description=f"{text} ({_READ_ONLY})", read_only=True, **kw)

        def frange(lo: float, hi: float) -> list[FloatingPointRange]:
            return [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]

        def irange(lo: int, hi: int) -> list[IntegerRange]:
            return [IntegerRange(from_value=lo, to_value=hi, step=1)]

        self.declare_parameter("world_file", "paper_known", ro("world YAML path or bundled name"))
        self.declare_parameter("host", "127.0.0.1", ro("address the Ice adapter binds"))
        self.declare_parameter(
            "port", DEFAULT_PORT, ro("Ice TCP port", integer_range=irange(0, 65535))
        )
        self.declare_parameter("identity", DEFAULT_IDENTITY, ro("Ice object identity"))
        self.declare_parameter(
            "rate",
            100.0,
            ro("physics and pose rate, Hz of sim time", floating_point_range=frange(1.0, 1000.0)),
        )
        self.declare_parameter(
            "time_scale",
            1.0,
            ro(
                "sim time / wall time; != 1 publishes /clock",
                floating_point_range=frange(0.01, 100.0),
            ),
        )
        self.declare_parameter(
            "wheel_noise",
            0.0,
            ro("wheel speed noise std dev, m/s", floating_point_range=frange(0.0, 1.0)),
        )
        self.declare_parameter(
            "wheel_slip",
            0.0,
            ro("fraction of rim speed lost to slip", floating_point_range=frange(0.0, 0.99)),
        )
        self.declare_parameter("seed", -1, ro("noise seed; -1: random"))
        self.declare_parameter(
            "ticks_per_revolution",
            DEFAULT_TICKS_PER_REVOLUTION,
            ro("encoder ticks per wheel revolution"),
        )
        self.declare_parameter(
            "left_port", 0, ro("motor port of the left wheel", integer_range=irange(0, 3))
        )
        self.declare_parameter(
            "right_port", 1, ro("motor port of the right wheel", integer_range=irange(0, 3))
        )
        self.declare_parameter("left_direction", 1, ro("+1 or -1: sense of the left motor"))
        self.declare_parameter("right_direction", 1, ro("+1 or -1: sense of the right motor"))
        self.declare_parameter(
            "motor_timeout",
            DEFAULT_MOTOR_TIMEOUT,
            ro(
                "emulated firmware watchdog: motors off after this long without a command, "
                "s of simulated time; 0 off",
                floating_point_range=frange(0.0, 60.0),
            ),
        )
        self.declare_parameter(
            "command_log", "", ro("JSON-lines file of received commands; empty: off")
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)

        p = self.get_parameter
        world = load_world(p("world_file").value)
        robot = world.robot
        self._config = DriveConfig(
            wheel_radius=robot.wheel_radius,
            ticks_per_revolution=p("ticks_per_revolution").value,
            left_port=p("left_port").value,
            right_port=p("right_port").value,
            left_direction=p("left_direction").value,
            right_direction=p("right_direction").value,
            acceleration=DEFAULT_ACCELERATION,
            max_wheel_speed=robot.max_wheel_speed,
            # The motors themselves run both ways; the robot's no-reverse rule is the bridge's.
            min_wheel_speed=min(robot.min_wheel_speed, -robot.max_wheel_speed),
        )
        seed = p("seed").value
        self._model = QwerkModel(
            world,
            self._config,
            p("wheel_noise").value,
            p("wheel_slip").value,
            None if seed < 0 else seed,
            float(p("motor_timeout").value),
        )
        self._world = world
        self._time_scale = float(p("time_scale").value)
        self._dt = 1.0 / float(p("rate").value)
        self._lock = threading.Lock()
        self._in_collision = False
        self._stale = False
        self._received = 0

        log_path = p("command_log").value
        self._log: IO[str] | None = None
        if log_path:
            Path(log_path).parent.mkdir(parents=True, exist_ok=True)
            self._log = open(log_path, "a", buffering=1)  # noqa: SIM115 - closed in on_shutdown

        self._status = StatusPublisher(self)
        self._pose_pub = self.create_publisher(PoseStamped, "ground_truth_pose", POSE)
        self._wheel_pub = self.create_publisher(WheelSpeeds, "applied_wheel_speeds", POSE)
        self._clock_pub = (
            self.create_publisher(Clock, "/clock", 10) if self._time_scale != 1.0 else None
        )
        self._epoch_pub = self.create_publisher(TimeMsg, "world_epoch", LATCHED)

        self._stop = threading.Event()
        self._server = MotorServer(
            self._on_command,
            p("host").value,
            p("port").value,
            p("identity").value,
            on_close=self._on_link_closed,
        )
        self._thread = threading.Thread(target=self._run, name="qwerk_physics", daemon=True)
        self._epoch = time.time()  # simulated time starts at the wall time of start
        self._epoch_pub.publish(_stamp(self._epoch))
        self._thread.start()
        self.get_logger().info(
            f"serving {p('identity').value} on tcp -h {self._server.host} -p {self._server.port}, "
            f"world {world.name}, time_scale {self._time_scale}"
        )
        self._status.set(PlannerStatus.OK, f"serving on port {self._server.port}")

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        # Every parameter is read-only (declared so); this only catches what the descriptors
        # cannot express.
        for prm in params:
            if prm.name in ("left_direction", "right_direction") and prm.value not in (1, -1):
                return SetParametersResult(successful=False, reason=f"{prm.name}: must be +1 or -1")
        return SetParametersResult(successful=True)

    # ----- Ice side (runs in the Ice server thread) ---------------------------------------------

    def _on_command(self, cmd: MotorCommandData | None, problem: str, t: float) -> None:
        problems = [problem] if problem else []
        if cmd is not None:
            problems += command_problems(cmd, self._config)
        with self._lock:
            self._received += 1
            if not problems and cmd is not None:
                self._model.apply(cmd)
                stale, self._stale = self._stale, False
            else:
                stale = False
            sim_time = self._model.time
        if self._log is not None:
            entry: dict[str, Any] = {"t": t, "sim_time": sim_time, "problems": problems}
            if cmd is not None:
                entry.update(
                    mask=list(cmd.mask),
                    modes=[m.name for m in cmd.modes],
                    positions=list(cmd.positions),
                    velocities=list(cmd.velocities),
                    accelerations=list(cmd.accelerations),
                    off=cmd.is_off,
                )
            self._log.write(json.dumps(entry) + "\n")
        if stale and cmd is not None and not cmd.is_off:
            self._status.set(PlannerStatus.OK, "motor commands arriving again")
        if problems:
            self.get_logger().warning(
                f"command not applied: {'; '.join(problems)}", throttle_duration_sec=1.0
            )
            self._status.set(PlannerStatus.INVALID_INPUT, "received an out-of-range motor command")

    def _on_link_closed(self, reason: str) -> None:
        if self._stop.is_set():
            return
        with self._lock:
            was_on = self._model.switch_off()
            self._stale = True  # the next command is reported as "arriving again"
        if was_on:
            self.get_logger().warning(f"commanding Ice connection closed ({reason}): motors off")
        with contextlib.suppress(Exception):  # the context may be shutting down
            self._status.set(
                PlannerStatus.CONNECTION_LOST,
                f"commanding Ice connection closed: motors off ({reason})",
            )

    # ----- physics loop -------------------------------------------------------------------------

    def _run(self) -> None:
        """Step the physics on schedule: step k (sim time k*dt) is due at wall k*dt/time_scale.

        A late loop runs the overdue steps back to back and publishes once per batch, so
        simulated time keeps pace with the wall clock on a loaded machine while the publishing
        rate degrades. More than 1 s of simulated time behind, the backlog is dropped (warned).
        """
        dt, scale = self._dt, self._time_scale
        sim_base = self._epoch
        wall0 = time.monotonic()
        steps = 0
        batch = max(1, round(0.1 / dt))  # at most 0.1 s of simulated time per publish
        while not self._stop.is_set():
            n = int((time.monotonic() - wall0) * scale / dt) - steps
            if n <= 0:
                self._stop.wait(wall0 + (steps + 1) * dt / scale - time.monotonic())
                continue
            if n * dt > 1.0:
                self.get_logger().warning(
                    f"physics {n * dt:.2f} s of simulated time behind; dropping the backlog",
                    throttle_duration_sec=5.0,
                )
                wall0 += (n - batch) * dt / scale
                n = batch
            n = min(n, batch)
            with self._lock:
                results = [self._model.advance(dt) for _ in range(n)]
                sim = sim_base + self._model.time
            steps += n
            try:
                for r in results:
                    self._react(r)
                self._publish(results[-1], sim)
            except Exception as exc:  # the context is shutting down: stop quietly
                if not self._stop.is_set() and self.context.ok():
                    self.get_logger().error(f"publish failed: {exc}")
                return

    def _publish(self, result: Any, sim: float) -> None:
        # Stamps are the physics time, so poses and their stamps agree exactly even when the
        # loop runs late; at time_scale 1 that is the wall clock.
        stamp = _stamp(sim)
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=stamp))
        pose = result.pose
        self._pose_pub.publish(pose_stamped(pose.x, pose.y, pose.theta, stamp, "map"))
        wheels = WheelSpeeds(left=float(result.left), right=float(result.right))
        wheels.header.stamp = stamp
        wheels.header.frame_id = "base_link"
        self._wheel_pub.publish(wheels)

    def _react(self, result: Any) -> None:
        """Report a motor timeout or the start and end of a collision (once each)."""
        if result.timed_out:
            self._stale = True
            self._status.set(
                PlannerStatus.STALE_INPUT, "no motor command within motor_timeout: motors off"
            )
        if result.collision is not None:
            if not self._in_collision:
                self._in_collision = True
                self._status.set(PlannerStatus.COLLISION, f"{result.collision}; motors stopped")
        elif self._in_collision and (result.left != 0.0 or result.right != 0.0):
            self._in_collision = False
            self._status.set(PlannerStatus.OK, "clear of obstacles, moving again")

    def on_shutdown(self) -> None:
        """Stop the physics, close the Ice adapter and the command log."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._server.close()
        if self._log is not None:
            self._log.close()
            self._log = None


def _factory() -> QwerkEmulator:
    try:
        return QwerkEmulator()
    except (HierplanError, InvalidParameterValueException) as exc:
        # A bad world file or a busy port: say so plainly and exit non-zero.
        import rclpy.logging

        rclpy.logging.get_logger("qwerk_emulator").fatal(str(exc))
        raise SystemExit(2) from exc


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run hierplan_terk_bridge qwerk_emulator``."""
    # Every ROS callback of the node is in its default (mutually exclusive) group and the link
    # or physics runs in its own thread, so a multi-threaded executor would overlap nothing and
    # only cost its spin loop's CPU.
    run_node(_factory, args, threads=1)
