"""Rim speed <-> ticks conversion, command building, validation and clamping."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierplan.terk import (
    DriveConfig,
    MotorCommandData,
    MotorMode,
    TerkCommandError,
    TerkConfigError,
    command_problems,
    off_command,
    sanitize_wheel_speeds,
    speed_command,
    wheel_targets,
)

CFG = DriveConfig()


def test_rim_speed_to_ticks_uses_radius_and_resolution() -> None:
    # One wheel revolution per second is 2 pi R m/s of rim travel.
    cfg = DriveConfig(wheel_radius=0.0254, ticks_per_revolution=1000.0, max_wheel_speed=1.0)
    assert cfg.rim_to_ticks(2 * math.pi * 0.0254, "left") == 1000
    assert cfg.ticks_to_rim(1000, "right") == pytest.approx(2 * math.pi * 0.0254)


def test_direction_signs_and_ports_are_honoured() -> None:
    cfg = DriveConfig(left_port=3, right_port=2, right_direction=-1)
    cmd = speed_command(cfg, 0.1, 0.1)
    t = cfg.rim_to_ticks(0.1, "left")
    assert t > 0
    assert cmd.velocities == (0, 0, -t, t)
    assert cmd.mask == (False, False, True, True)
    assert cmd.modes[2:] == (MotorMode.SPEED, MotorMode.SPEED)
    assert cmd.accelerations[2:] == (16000, 16000)
    left, right = wheel_targets(cmd, cfg)
    assert left == pytest.approx(0.1, abs=1e-4)
    assert right == pytest.approx(0.1, abs=1e-4)


def test_off_command_switches_every_port_off() -> None:
    cmd = off_command(CFG)
    assert cmd.is_off
    assert cmd.mask == (True,) * 4
    assert cmd.velocities == (0,) * 4
    assert wheel_targets(cmd, CFG) == (0.0, 0.0)
    assert not speed_command(CFG, 0.1, 0.1).is_off


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"wheel_radius": 0.0}, "wheel_radius"),
        ({"ticks_per_revolution": float("nan")}, "ticks_per_revolution"),
        ({"left_port": 4}, "left_port"),
        ({"left_port": 1, "right_port": 1}, "right_port"),
        ({"right_direction": 0}, "right_direction"),
        ({"acceleration": 0}, "acceleration"),
        ({"acceleration": 2.5}, "acceleration"),
        ({"min_wheel_speed": 0.5}, "min_wheel_speed"),
        ({"max_wheel_speed": 1e9}, "32-bit"),
    ],
)
def test_bad_drive_config_is_refused(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(TerkConfigError, match=match):
        DriveConfig(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_speeds_are_refused(bad: float) -> None:
    s = sanitize_wheel_speeds(bad, 0.1, CFG)
    assert s.refused
    assert (s.left, s.right) == (0.0, 0.0)
    assert "non-finite" in s.problems[0]
    with pytest.raises(TerkCommandError, match="finite"):
        speed_command(CFG, bad, 0.1)
    with pytest.raises(TerkCommandError, match="finite"):
        CFG.rim_to_ticks(bad, "left")


def test_negative_speed_is_raised_to_the_minimum() -> None:
    s = sanitize_wheel_speeds(-0.05, 0.1, CFG)
    assert not s.refused
    assert (s.left, s.right) == (0.0, 0.1)
    assert "below the limit" in s.problems[0]


def test_over_limit_is_scaled_keeping_the_curvature() -> None:
    s = sanitize_wheel_speeds(0.3, 0.6, CFG)
    assert s.right == pytest.approx(CFG.max_wheel_speed)
    assert s.left / s.right == pytest.approx(0.5)
    assert "above the limit" in s.problems[0]


def test_clean_speeds_pass_unchanged() -> None:
    s = sanitize_wheel_speeds(0.1, 0.12, CFG)
    assert (s.left, s.right, s.problems, s.refused) == (0.1, 0.12, (), False)


def test_speed_command_refuses_unsanitised_values() -> None:
    with pytest.raises(TerkCommandError, match="sanitise"):
        speed_command(CFG, 0.5, 0.1)


@settings(max_examples=300)
@given(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1, -1]),
)
def test_any_input_gives_an_in_range_command(left: float, right: float, sign: int) -> None:
    cfg = DriveConfig(left_direction=sign)
    s = sanitize_wheel_speeds(left, right, cfg)
    assert cfg.min_wheel_speed <= s.left <= cfg.max_wheel_speed
    assert cfg.min_wheel_speed <= s.right <= cfg.max_wheel_speed
    cmd = speed_command(cfg, s.left, s.right)
    assert command_problems(cmd, cfg) == []
    assert all(abs(v) <= cfg.max_ticks for v in cmd.velocities)


def test_command_problems_names_each_fault() -> None:
    n = 4
    short = MotorCommandData((True,) * 3, (MotorMode.SPEED,) * 3, (0,) * 3, (0,) * 3, (1,) * 3)
    assert any("mask has 3 elements" in p for p in command_problems(short, CFG))
    fast = MotorCommandData(
        (True,) * n, (MotorMode.SPEED,) * n, (0,) * n, (CFG.max_ticks + 1, 0, 0, 0), (1,) * n
    )
    assert command_problems(fast, CFG) == [
        f"port 0: velocity {CFG.max_ticks + 1} ticks/s beyond the limit {CFG.max_ticks}"
    ]
    no_acc = MotorCommandData((True,) * n, (MotorMode.SPEED,) * n, (0,) * n, (0,) * n, (0,) * n)
    assert len(command_problems(no_acc, CFG)) == n
    # Unmasked ports are not checked: they take no command.
    quiet = MotorCommandData((False,) * n, (MotorMode.SPEED,) * n, (0,) * n, (10**9,) * n, (0,) * n)
    assert command_problems(quiet, CFG) == []
