"""The emulator's motors and robot: acceleration ramps, kinematics, noise, collisions."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from hierplan.kinematics import Pose2D, step
from hierplan.terk import (
    DriveConfig,
    MotorMode,
    QwerkModel,
    TerkConfigError,
    disc_collision,
    off_command,
    speed_command,
)
from hierplan.world import load_world

CFG = DriveConfig()


@pytest.fixture(scope="module")
def world():  # type: ignore[no-untyped-def]
    return load_world("paper_known")


def test_starts_at_the_world_start_pose(world) -> None:  # type: ignore[no-untyped-def]
    m = QwerkModel(world, CFG)
    assert (m.pose.x, m.pose.y, m.pose.theta) == world.start


def test_speed_ramps_at_the_commanded_acceleration(world) -> None:  # type: ignore[no-untyped-def]
    m = QwerkModel(world, CFG)
    m.apply(speed_command(CFG, 0.1, 0.1))
    target = CFG.rim_to_ticks(0.1, "left")
    dt = 0.01
    m.advance(dt)
    assert m.motors[0].velocity == pytest.approx(CFG.acceleration * dt)
    for _ in range(200):
        m.advance(dt)
    assert m.motors[0].velocity == target
    m.apply(off_command(CFG))
    m.advance(dt)
    assert m.motors[0].velocity == pytest.approx(target - CFG.acceleration * dt)
    for _ in range(200):
        m.advance(dt)
    assert m.rim_speeds() == (0.0, 0.0)


def test_steady_motion_follows_the_kinematics(world) -> None:  # type: ignore[no-untyped-def]
    cfg = DriveConfig(acceleration=10**7)  # reaches speed within one step
    m = QwerkModel(world, cfg)
    m.apply(speed_command(cfg, 0.05, 0.1))
    m.advance(0.01)
    vl, vr = m.rim_speeds()
    p0 = m.pose
    for _ in range(100):
        m.advance(0.01)
    expect = step(p0, vl, vr, world.robot.wheel_separation, 1.0)
    assert m.pose.x == pytest.approx(expect.x, abs=1e-6)
    assert m.pose.y == pytest.approx(expect.y, abs=1e-6)
    assert m.pose.theta == pytest.approx(expect.theta, abs=1e-6)


def test_position_mode_stops_at_the_target(world) -> None:  # type: ignore[no-untyped-def]
    from hierplan.terk import MotorCommandData

    m = QwerkModel(world, CFG)
    cmd = MotorCommandData(
        (True, False, False, False),
        (MotorMode.POSITION, MotorMode.OFF, MotorMode.OFF, MotorMode.OFF),
        (500, 0, 0, 0),
        (1000, 0, 0, 0),
        (16000, 0, 0, 0),
    )
    m.apply(cmd)
    for _ in range(300):
        m.advance(0.01)
    assert m.motors[0].position == pytest.approx(500, abs=20)
    assert abs(m.motors[0].velocity) < 1000


def test_noise_and_slip_are_seeded(world) -> None:  # type: ignore[no-untyped-def]
    def run(seed: int, noise: float, slip: float) -> Pose2D:
        m = QwerkModel(world, CFG, wheel_noise=noise, wheel_slip=slip, seed=seed)
        m.apply(speed_command(CFG, 0.1, 0.1))
        for _ in range(100):
            m.advance(0.01)
        return m.pose

    clean = run(1, 0.0, 0.0)
    assert run(7, 0.01, 0.0) == run(7, 0.01, 0.0)
    assert run(7, 0.01, 0.0) != run(8, 0.01, 0.0)
    assert run(7, 0.01, 0.0) != clean
    slipped = run(1, 0.0, 0.2)
    travelled = clean.x - world.start[0]
    assert slipped.x - world.start[0] == pytest.approx(0.8 * travelled, rel=1e-6)


def test_a_stopped_robot_does_not_drift_with_noise(world) -> None:  # type: ignore[no-untyped-def]
    m = QwerkModel(world, CFG, wheel_noise=0.05, seed=3)
    for _ in range(50):
        m.advance(0.01)
    assert (m.pose.x, m.pose.y, m.pose.theta) == world.start


def test_collision_stops_the_robot_outside_the_obstacle(tmp_path: Path) -> None:
    path = tmp_path / "wall.yaml"
    path.write_text(
        "field: [2.0, 1.0]\nstart: [0.3, 0.5, 0.0]\ngoal: [1.8, 0.5]\n"
        "obstacles:\n  - [[0.6, 0.2], [0.8, 0.2], [0.8, 0.8], [0.6, 0.8]]\n"
    )
    w = load_world(path)
    cfg = DriveConfig(acceleration=10**6)
    m = QwerkModel(w, cfg)
    m.apply(speed_command(cfg, 0.15, 0.15))
    hits = []
    for _ in range(400):
        s = m.advance(0.01)
        if s.collision:
            hits.append(s)
    assert hits, "driving into the wall must report a collision"
    assert "obstacle" in hits[0].collision  # type: ignore[operator]
    # It never got closer than the robot radius, and the motors are stopped.
    assert m.pose.x < 0.6 - w.robot.radius
    assert m.pose.x > 0.6 - w.robot.radius - 0.01
    assert m.rim_speeds() == (0.0, 0.0)
    assert hits[-1].left == hits[-1].right == 0.0


def test_disc_collision_reports_the_field_edge(world) -> None:  # type: ignore[no-untyped-def]
    assert disc_collision(world, 0.05, 1.0) is not None
    assert "field edge" in str(disc_collision(world, 0.05, 1.0))
    assert disc_collision(world, *world.start[:2]) is None


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"wheel_noise": -1.0}, "wheel_noise"), ({"wheel_slip": 1.0}, "wheel_slip")],
)
def test_bad_model_parameters_are_refused(world, kwargs, match) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(TerkConfigError, match=match):
        QwerkModel(world, CFG, **kwargs)


def test_bad_time_step_is_refused(world) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(TerkConfigError, match="dt"):
        QwerkModel(world, CFG).advance(math.nan)


def test_motor_timeout_switches_the_motors_off(world) -> None:  # type: ignore[no-untyped-def]
    m = QwerkModel(world, CFG, motor_timeout=0.5)
    m.apply(speed_command(CFG, 0.1, 0.1))
    flags = [m.advance(0.01).timed_out for _ in range(100)]
    assert not any(flags[:50])
    assert flags.count(True) == 1, "reported once, when it trips"
    assert all(mo.mode is MotorMode.OFF for mo in m.motors)
    for _ in range(100):
        m.advance(0.01)
    assert m.rim_speeds() == (0.0, 0.0)
    # Without a timeout the last command stays applied.
    keep = QwerkModel(world, CFG)
    keep.apply(speed_command(CFG, 0.1, 0.1))
    for _ in range(300):
        keep.advance(0.01)
    assert keep.rim_speeds()[0] == pytest.approx(0.1, abs=1e-4)
    with pytest.raises(TerkConfigError, match="motor_timeout"):
        QwerkModel(world, CFG, motor_timeout=-1.0)


def test_switch_off_ramps_every_motor_to_rest(world) -> None:  # type: ignore[no-untyped-def]
    m = QwerkModel(world, CFG)
    m.apply(speed_command(CFG, 0.1, 0.1))
    for _ in range(50):
        m.advance(0.01)
    assert m.rim_speeds()[0] > 0.05
    assert m.switch_off()
    assert all(x.mode is MotorMode.OFF for x in m.motors)
    for _ in range(100):
        m.advance(0.01)
    assert m.rim_speeds() == (0.0, 0.0)
    assert not m.switch_off(), "already off"


def test_the_bounding_circle_rejection_never_changes_the_contact_test() -> None:
    import numpy as np

    from hierplan.sim.worlds import random_world
    from hierplan.terk.physics import obstacle_bounds

    w = random_world(25, 4)
    bounds = obstacle_bounds(w)
    rng = np.random.default_rng(0)
    for x, y in rng.uniform([0.0, 0.0], w.field_size, size=(3000, 2)):
        assert disc_collision(w, x, y, bounds=bounds) == disc_collision(w, x, y)


def test_a_concave_obstacle_collides_by_its_outline_not_its_hull() -> None:
    world = load_world("concave_field")  # U: arms y 0.75-0.9 and 1.5-1.65, back x 1.95-2.1
    r = world.robot.radius
    assert disc_collision(world, 1.7, 1.2) is None  # in the notch, 0.3 m from either arm
    assert disc_collision(world, 1.7, 0.9 + r + 1e-6) is None
    hit = disc_collision(world, 1.7, 0.9 + r - 1e-6)
    assert hit is not None
    assert "obstacle 0" in hit
    assert disc_collision(world, 1.95 - r + 1e-6, 1.2) is not None  # the back wall from inside
    m = QwerkModel(world, CFG)
    m.pose = Pose2D(1.6, 1.2, 0.0)  # in the notch, facing the back wall
    m.apply(speed_command(CFG, 0.15, 0.15))
    hits = [s for s in (m.advance(0.01) for _ in range(500)) if s.collision]
    assert hits
    assert hits[0].pose.x <= 1.95 - r  # stopped clear of the back wall's inner face
