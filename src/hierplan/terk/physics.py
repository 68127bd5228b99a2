"""The Qwerk emulator's physics: four motors with acceleration limits driving the TeRK robot.

Each motor port tracks an encoder velocity (ticks/s) and position (ticks). A speed command sets
the port's target velocity and acceleration; on every step the velocity moves toward the target
by at most ``acceleration * dt`` (the motor ramp a Qwerk applies). Position mode drives toward
the target position at the commanded speed. MotorOff ramps the wheel to rest at the port's last
acceleration (a small robot on carpet does not coast far).

The two drive ports give rim speeds; the pose follows the exact-arc kinematics of
:func:`hierplan.kinematics.step` (paper Eqs. 6-8), with the mean rim speed over the step. Optional
wheel slip (a fraction of the rim speed lost) and Gaussian wheel noise (m/s, only while a wheel
turns) come from a seeded generator, so a run repeats exactly.

A step that would bring the robot disc into contact with an obstacle or the field edge is not
taken: the robot stays at its last clear pose, every motor is stopped, and the step reports the
collision, so motion through an obstacle is never silent. Obstacles are where they are at the
model's time (:meth:`hierplan.world.World.at`): a moving obstacle keeps to its course whatever
the robot does, so one that runs into the robot (even a standing one) is a collision, reported
on every step while they touch.

A motor timeout switches every motor off when commands stop arriving (an emulated firmware
watchdog; the emulator node enables it with :data:`DEFAULT_MOTOR_TIMEOUT`).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

import numpy as np

from hierplan.kinematics import Pose2D, step
from hierplan.terk.errors import TerkConfigError
from hierplan.terk.motor import DriveConfig, MotorCommandData, MotorMode
from hierplan.world import World

__all__ = [
    "DEFAULT_MOTOR_TIMEOUT",
    "EmulatorStep",
    "MotorState",
    "QwerkModel",
    "disc_collision",
    "obstacle_bounds",
]

#: s; the emulated firmware watchdog of the emulator node: five missed sends of a 20 Hz bridge.
DEFAULT_MOTOR_TIMEOUT = 0.25


def obstacle_bounds(world: World) -> tuple[tuple[float, float, float], ...]:
    """Per obstacle of ``world`` (in order), a bounding circle (centre x, y and radius, m) for
    :func:`disc_collision`'s quick rejection."""
    out = []
    for poly in world.obstacles:
        c = poly.vertices.mean(axis=0)
        r = float(np.hypot(*(poly.vertices - c).T).max())
        out.append((float(c[0]), float(c[1]), r))
    return tuple(out)


def disc_collision(
    world: World,
    x: float,
    y: float,
    radius: float | None = None,
    bounds: tuple[tuple[float, float, float], ...] | None = None,
    t: float = 0.0,
) -> str | None:
    """Describe how a robot disc at (x, y) (m) touches an obstacle or the field edge, or None.

    ``radius`` defaults to the world's robot radius (m). Touching (distance equal to the radius)
    counts as contact. Obstacles are taken where they are at world time ``t`` (s); a moving one
    is named so, with the time. ``bounds`` (:func:`obstacle_bounds` of ``world``) skips the
    exact test for obstacles whose bounding circle is farther than the radius; it is ignored
    when ``world`` has motions (the pieces move).
    """
    r = world.robot.radius if radius is None else radius
    field = world
    if world.motions:
        field, bounds = world.at(t), None
    for k, (oid, poly) in enumerate(zip(field.obstacle_ids, field.obstacles, strict=True)):
        if bounds is not None:
            cx, cy, br = bounds[k]
            if math.hypot(x - cx, y - cy) - br > r:
                continue
        dist = -poly.margin((x, y))
        if dist <= r:
            what = (
                f"moving obstacle {oid} at t = {t:.2f} s"
                if oid in world.moving_ids
                else f"obstacle {oid}"
            )
            return f"robot at ({x:.3f}, {y:.3f}) touches {what} (clearance {dist - r:.3f} m)"
    edge = min(x, y, world.width - x, world.height - y)
    if edge <= r:
        return f"robot at ({x:.3f}, {y:.3f}) touches the field edge (clearance {edge - r:.3f} m)"
    return None


@dataclass
class MotorState:
    """One motor port: mode, encoder velocity (ticks/s), position (ticks), targets."""

    mode: MotorMode = MotorMode.OFF
    velocity: float = 0.0
    position: float = 0.0
    target_velocity: float = 0.0
    target_position: float = 0.0
    acceleration: float = 0.0

    def advance(self, dt: float) -> None:
        """Ramp the velocity toward the mode's target and integrate the position over ``dt`` s."""
        if self.mode is MotorMode.POSITION:
            err = self.target_position - self.position
            speed = min(abs(self.target_velocity), abs(err) / dt) if dt > 0 else 0.0
            want = math.copysign(speed, err)
        elif self.mode is MotorMode.SPEED:
            want = self.target_velocity
        else:
            want = 0.0
        v0 = self.velocity
        dv = self.acceleration * dt
        self.velocity = min(max(want, v0 - dv), v0 + dv)
        self.position += 0.5 * (v0 + self.velocity) * dt

    def stop(self) -> None:
        """Stop dead (collision): velocity 0, motor off."""
        self.mode = MotorMode.OFF
        self.velocity = 0.0
        self.target_velocity = 0.0


@dataclass(frozen=True)
class EmulatorStep:
    """The result of one :meth:`QwerkModel.advance`: pose, motor rim speeds (m/s), collision."""

    pose: Pose2D
    left: float
    right: float
    collision: str | None
    timed_out: bool = False


class QwerkModel:
    """The simulated Qwerk and TeRK robot in ``world``, starting at the world's start pose.

    Args:
        world: field, obstacles, robot geometry (wheel separation, radius), start pose.
        config: port mapping and encoder scale (must match the bridge's).
        wheel_noise: standard deviation (m/s) of Gaussian noise added to each turning wheel's
            rim speed per step; 0 disables.
        wheel_slip: fraction in [0, 1) of rim speed lost to slip; 0 disables.
        seed: seed of the noise generator (None: nondeterministic).
        motor_timeout: s; when > 0, every motor is switched off once no command arrived for
            this long, in simulated time (an emulated firmware watchdog). 0, off, here so the
            model alone integrates freely; the emulator node defaults to
            :data:`DEFAULT_MOTOR_TIMEOUT`.

    Raises:
        TerkConfigError: noise, slip or timeout out of range.
    """

    def __init__(
        self,
        world: World,
        config: DriveConfig,
        wheel_noise: float = 0.0,
        wheel_slip: float = 0.0,
        seed: int | None = None,
        motor_timeout: float = 0.0,
    ) -> None:
        if not math.isfinite(wheel_noise) or wheel_noise < 0:
            raise TerkConfigError(f"wheel_noise: must be finite and >= 0 m/s, got {wheel_noise!r}")
        if not math.isfinite(wheel_slip) or not 0 <= wheel_slip < 1:
            raise TerkConfigError(f"wheel_slip: must be in [0, 1), got {wheel_slip!r}")
        if not math.isfinite(motor_timeout) or motor_timeout < 0:
            raise TerkConfigError(
                f"motor_timeout: must be finite and >= 0 s, got {motor_timeout!r}"
            )
        self.motor_timeout = motor_timeout
        self._last_command = 0.0
        self.world = world
        self._bounds = obstacle_bounds(world)
        self.config = config
        self.wheel_noise = wheel_noise
        self.wheel_slip = wheel_slip
        self._rng = random.Random(seed)
        self.motors = [MotorState() for _ in range(config.num_ports)]
        self.pose = Pose2D(*world.start)
        self.time = 0.0

    def apply(self, cmd: MotorCommandData) -> None:
        """Take a (validated) motor command: each masked port gets its mode and targets."""
        self._last_command = self.time
        for port, motor in enumerate(self.motors):
            if port >= len(cmd.mask) or not cmd.mask[port]:
                continue
            motor.mode = cmd.modes[port]
            motor.target_velocity = float(cmd.velocities[port])
            motor.target_position = float(cmd.positions[port])
            if cmd.accelerations[port] > 0:
                motor.acceleration = float(cmd.accelerations[port])

    def switch_off(self) -> bool:
        """Switch every motor off (each ramps to rest at its last acceleration), as MotorOff
        does; returns whether any motor was on. Used when the commanding link is lost."""
        was_on = False
        for m in self.motors:
            if m.mode is not MotorMode.OFF:
                m.mode = MotorMode.OFF
                was_on = True
        return was_on

    def rim_speeds(self) -> tuple[float, float]:
        """Current motor rim speeds (m/s) of the left and right wheels (before slip/noise)."""
        c = self.config
        return (
            c.ticks_to_rim(self.motors[c.left_port].velocity, "left"),
            c.ticks_to_rim(self.motors[c.right_port].velocity, "right"),
        )

    def _ground_speed(self, rim: float) -> float:
        v = rim * (1.0 - self.wheel_slip)
        if self.wheel_noise > 0 and rim != 0.0:
            v += self._rng.gauss(0.0, self.wheel_noise)
        return v

    def advance(self, dt: float) -> EmulatorStep:
        """Advance ``dt`` seconds (> 0): ramp the motors, move the robot, check for contact.

        Raises:
            TerkConfigError: ``dt`` is not a finite positive number.
        """
        if not math.isfinite(dt) or dt <= 0:
            raise TerkConfigError(f"dt: must be finite and > 0 s, got {dt!r}")
        timed_out = False
        if self.motor_timeout > 0 and self.time - self._last_command > self.motor_timeout:
            timed_out = self.switch_off()
        l0, r0 = self.rim_speeds()
        for m in self.motors:
            m.advance(dt)
        l1, r1 = self.rim_speeds()
        vl = self._ground_speed(0.5 * (l0 + l1))
        vr = self._ground_speed(0.5 * (r0 + r1))
        self.time += dt
        new = step(self.pose, vl, vr, self.world.robot.wheel_separation, dt)
        hit = disc_collision(self.world, new.x, new.y, bounds=self._bounds, t=self.time)
        if hit is not None:
            for m in self.motors:
                m.stop()
            return EmulatorStep(self.pose, 0.0, 0.0, hit, timed_out)
        self.pose = new
        return EmulatorStep(new, l1, r1, None, timed_out)
