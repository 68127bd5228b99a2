"""Wheel rim speeds <-> Qwerk motor commands: unit conversion, validation and clamping.

The Qwerk drives four motor ports; a :class:`MotorCommandData` carries one element per port in
each of five sequences (mask, mode, position, velocity, acceleration), as the Slice
``TeRK::MotorCommand`` does. Velocities are encoder ticks per second, accelerations ticks per
second squared, positions ticks. The mapping from the robot's left/right wheel to a port, the
encoder resolution and the sense of rotation of each motor are hardware facts hierplan does not
know for certain, so every one of them is a field of :class:`DriveConfig`.

Conversion (rim speed ``v`` in m/s, wheel radius ``R`` in m, ``N`` ticks per wheel revolution,
direction sign ``s`` = +1 or -1)::

    ticks/s = s * v / R * N / (2 pi)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

from hierplan.terk.errors import TerkCommandError, TerkConfigError

__all__ = [
    "DEFAULT_ACCELERATION",
    "DEFAULT_TICKS_PER_REVOLUTION",
    "INT32_MAX",
    "NUM_PORTS",
    "DriveConfig",
    "MotorCommandData",
    "MotorMode",
    "SanitizedSpeeds",
    "command_problems",
    "off_command",
    "sanitize_wheel_speeds",
    "speed_command",
    "wheel_targets",
]

#: Motor ports on a Qwerk.
NUM_PORTS = 4
#: ticks/s^2; the value public TeRK clients commonly sent.
DEFAULT_ACCELERATION = 16000
#: Encoder ticks per wheel revolution. Not documented for the TeRK robot: a placeholder that
#: real hardware must confirm (parameter ``ticks_per_revolution`` of both nodes).
DEFAULT_TICKS_PER_REVOLUTION = 4096.0
#: The Slice ``int`` is 32-bit: nothing outside +-INT32_MAX can be marshalled.
INT32_MAX = 2**31 - 1


class MotorMode(IntEnum):
    """Per-port motor mode; the values are the Slice enumerator ordinals (see ``qwerk.ice``)."""

    SPEED = 0  # MotorSpeedControl
    POSITION = 1  # MotorPositionControl
    OFF = 2  # MotorOff


@dataclass(frozen=True)
class DriveConfig:
    """How the two drive wheels map onto the Qwerk's motor ports, and their limits.

    Attributes:
        wheel_radius: m (the paper's R = 1 in).
        ticks_per_revolution: encoder ticks per wheel revolution (> 0).
        left_port, right_port: motor port indices in ``0 .. num_ports-1``, distinct.
        left_direction, right_direction: +1 when positive ticks drive that wheel forward, -1
            when the motor is mounted mirrored.
        acceleration: ticks/s^2 sent with every speed command (> 0, a 32-bit int).
        max_wheel_speed: largest rim speed (m/s) the bridge ever commands.
        min_wheel_speed: smallest rim speed (m/s); 0 means the robot never reverses (paper).
        num_ports: motor ports on the controller (4 on a Qwerk).

    Raises:
        TerkConfigError: a field is out of range (message names it).
    """

    wheel_radius: float = 0.0254
    ticks_per_revolution: float = DEFAULT_TICKS_PER_REVOLUTION
    left_port: int = 0
    right_port: int = 1
    left_direction: int = 1
    right_direction: int = 1
    acceleration: int = DEFAULT_ACCELERATION
    max_wheel_speed: float = 0.1524
    min_wheel_speed: float = 0.0
    num_ports: int = NUM_PORTS
    _scale: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> TerkConfigError:
            return TerkConfigError(f"{name}: {why}, got {getattr(self, name)!r}")

        for name in ("wheel_radius", "ticks_per_revolution", "max_wheel_speed"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
                raise bad(name, "must be a finite number > 0")
        if not math.isfinite(self.min_wheel_speed) or self.min_wheel_speed > self.max_wheel_speed:
            raise bad("min_wheel_speed", "must be finite and <= max_wheel_speed")
        if -self.min_wheel_speed > self.max_wheel_speed:
            raise bad("min_wheel_speed", "reverse limit may not exceed max_wheel_speed")
        if not isinstance(self.num_ports, int) or self.num_ports < 2:
            raise bad("num_ports", "must be an integer >= 2")
        for name in ("left_port", "right_port"):
            p = getattr(self, name)
            if isinstance(p, bool) or not isinstance(p, int) or not 0 <= p < self.num_ports:
                raise bad(name, f"must be a port index in 0..{self.num_ports - 1}")
        if self.left_port == self.right_port:
            raise bad("right_port", "must differ from left_port")
        for name in ("left_direction", "right_direction"):
            if getattr(self, name) not in (1, -1):
                raise bad(name, "must be +1 or -1")
        a = self.acceleration
        if isinstance(a, bool) or not isinstance(a, int) or not 0 < a <= INT32_MAX:
            raise bad("acceleration", f"must be an integer tick/s^2 in 1..{INT32_MAX}")
        scale = self.ticks_per_revolution / (2.0 * math.pi * self.wheel_radius)
        if self.max_wheel_speed * scale > INT32_MAX:
            raise bad("max_wheel_speed", "gives more ticks/s than a 32-bit int holds")
        object.__setattr__(self, "_scale", scale)

    @property
    def ticks_per_metre(self) -> float:
        """Encoder ticks per metre of rim travel."""
        return self._scale

    def direction(self, side: str) -> int:
        """The direction sign of ``side`` ("left" or "right")."""
        return self.left_direction if side == "left" else self.right_direction

    def rim_to_ticks(self, speed: float, side: str) -> int:
        """Rim speed (m/s, positive forward) of wheel ``side`` -> motor velocity (ticks/s, int).

        Raises:
            TerkCommandError: ``speed`` is not finite.
        """
        if not math.isfinite(speed):
            raise TerkCommandError(f"{side} wheel speed must be finite, got {speed!r}")
        return round(self.direction(side) * speed * self._scale)

    def ticks_to_rim(self, ticks: float, side: str) -> float:
        """Motor velocity (ticks/s) of wheel ``side`` -> rim speed (m/s, positive forward)."""
        return self.direction(side) * ticks / self._scale

    @property
    def max_ticks(self) -> int:
        """The largest velocity magnitude (ticks/s) a command from these limits can carry."""
        return round(max(self.max_wheel_speed, -self.min_wheel_speed) * self._scale)


@dataclass(frozen=True)
class SanitizedSpeeds:
    """The outcome of :func:`sanitize_wheel_speeds`.

    ``refused`` is true when the input cannot be repaired (NaN or infinite): then ``left`` and
    ``right`` are 0 and the caller must stop the motors. ``problems`` names every fault found
    (empty for a clean command); ``left``/``right`` are rim speeds in m/s.
    """

    left: float
    right: float
    problems: tuple[str, ...] = ()
    refused: bool = False


def sanitize_wheel_speeds(left: float, right: float, config: DriveConfig) -> SanitizedSpeeds:
    """Make a rim-speed pair (m/s) safe to send, never letting a bad value through.

    - NaN or infinite in either wheel: refused (both 0, ``refused=True``).
    - Below ``min_wheel_speed`` (e.g. negative when the robot may not reverse): raised to it.
    - Above ``max_wheel_speed``: both wheels scaled down by the same factor, which keeps the
      ratio and so the arc's curvature, then clipped to the limits.
    """
    if not (math.isfinite(left) and math.isfinite(right)):
        return SanitizedSpeeds(0.0, 0.0, (f"non-finite wheel speeds ({left!r}, {right!r})",), True)
    lo, hi = config.min_wheel_speed, config.max_wheel_speed
    problems: list[str] = []
    top = max(left, right)
    if top > hi:
        problems.append(f"wheel speeds ({left:.4g}, {right:.4g}) m/s above the limit {hi:.4g} m/s")
        k = hi / top
        left, right = left * k, right * k
    if min(left, right) < lo:
        problems.append(f"wheel speeds ({left:.4g}, {right:.4g}) m/s below the limit {lo:.4g} m/s")
    left = min(max(left, lo), hi)
    right = min(max(right, lo), hi)
    return SanitizedSpeeds(left, right, tuple(problems))


@dataclass(frozen=True)
class MotorCommandData:
    """A ``TeRK::MotorCommand`` as plain Python: one element per port in each sequence.

    Units: positions ticks, velocities ticks/s, accelerations ticks/s^2.
    """

    mask: tuple[bool, ...]
    modes: tuple[MotorMode, ...]
    positions: tuple[int, ...]
    velocities: tuple[int, ...]
    accelerations: tuple[int, ...]

    @property
    def is_off(self) -> bool:
        """True when every masked port is switched off (and at least one port is masked)."""
        masked = [m for m, on in zip(self.modes, self.mask, strict=False) if on]
        return bool(masked) and all(m is MotorMode.OFF for m in masked)


def speed_command(config: DriveConfig, left: float, right: float) -> MotorCommandData:
    """A speed-control command for the two drive ports (others unmasked).

    ``left``/``right`` are rim speeds in m/s and must already be sanitised.

    Raises:
        TerkCommandError: a speed is non-finite or outside the configured limits.
    """
    for side, v in (("left", left), ("right", right)):
        if not math.isfinite(v):
            raise TerkCommandError(f"{side} wheel speed must be finite, got {v!r}")
        if not config.min_wheel_speed - 1e-12 <= v <= config.max_wheel_speed + 1e-12:
            raise TerkCommandError(
                f"{side} wheel speed {v!r} m/s outside [{config.min_wheel_speed}, "
                f"{config.max_wheel_speed}] m/s; sanitise it first"
            )
    n = config.num_ports
    mask = [False] * n
    modes = [MotorMode.OFF] * n
    vel = [0] * n
    acc = [0] * n
    for side, port, v in (("left", config.left_port, left), ("right", config.right_port, right)):
        mask[port] = True
        modes[port] = MotorMode.SPEED
        vel[port] = max(-config.max_ticks, min(config.max_ticks, config.rim_to_ticks(v, side)))
        acc[port] = config.acceleration
    return MotorCommandData(tuple(mask), tuple(modes), (0,) * n, tuple(vel), tuple(acc))


def off_command(config: DriveConfig) -> MotorCommandData:
    """MotorOff on every port (not only the drive ports: stopping is the safe default)."""
    n = config.num_ports
    return MotorCommandData(
        (True,) * n, (MotorMode.OFF,) * n, (0,) * n, (0,) * n, (config.acceleration,) * n
    )


def command_problems(cmd: MotorCommandData, config: DriveConfig) -> list[str]:
    """Every way ``cmd`` is malformed or out of range for ``config`` (empty when fine).

    Checked: sequence lengths equal ``num_ports``; mode values known; masked speed-mode
    velocities within ``max_ticks``; masked accelerations > 0. Positions are not range-checked
    (any 32-bit tick count is a valid target).
    """
    out: list[str] = []
    n = config.num_ports
    for name in ("mask", "modes", "positions", "velocities", "accelerations"):
        got = len(getattr(cmd, name))
        if got != n:
            out.append(f"{name} has {got} elements, expected {n}")
    if out:
        return out
    for port in range(n):
        if not cmd.mask[port]:
            continue
        # (Unknown mode ordinals are refused when decoding, see hierplan.terk.ice.from_ice.)
        if cmd.modes[port] is not MotorMode.OFF:
            v = cmd.velocities[port]
            if abs(v) > config.max_ticks:
                out.append(f"port {port}: velocity {v} ticks/s beyond the limit {config.max_ticks}")
            if cmd.accelerations[port] <= 0:
                out.append(f"port {port}: acceleration {cmd.accelerations[port]} must be > 0")
    return out


def wheel_targets(cmd: MotorCommandData, config: DriveConfig) -> tuple[float | None, float | None]:
    """Commanded rim speeds (m/s) of the (left, right) wheels; ``None`` where a wheel is not
    masked or not in speed mode, 0 where it is switched off.

    Raises:
        TerkCommandError: the sequence lengths do not match ``num_ports``.
    """
    if len(cmd.mask) != config.num_ports or len(cmd.velocities) != config.num_ports:
        raise TerkCommandError(f"command does not have {config.num_ports} ports")
    out: list[float | None] = []
    for side, port in (("left", config.left_port), ("right", config.right_port)):
        if not cmd.mask[port]:
            out.append(None)
        elif cmd.modes[port] is MotorMode.OFF:
            out.append(0.0)
        elif cmd.modes[port] is MotorMode.SPEED:
            out.append(config.ticks_to_rim(cmd.velocities[port], side))
        else:
            out.append(None)
    return out[0], out[1]
