"""measure_fault: stop time, distance, recovery and clearance from a ground-truth track."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hierplan.faults import REST_SPEED, field_clearance, measure_fault, point_speed
from hierplan.world import load_world

WORLD = load_world("paper_known")


def track(segments: list[tuple[float, float]], dt: float = 0.01) -> np.ndarray:
    """Straight driving along +x from (0.5, 0.3): each segment (duration s, speed m/s)."""
    rows = [(0.0, 0.5, 0.3, 0.0)]
    for duration, v in segments:
        for _ in range(round(duration / dt)):
            t, x, y, th = rows[-1]
            rows.append((t + dt, x + v * dt, y, th))
    return np.array(rows)


def test_point_speed_counts_a_pivot_in_place_as_motion() -> None:
    t = np.arange(11) * 0.1
    pivot = np.column_stack([t, np.full(11, 1.0), np.full(11, 1.0), 0.5 * t])
    v = point_speed(pivot, half_track=0.07)
    assert v == pytest.approx(np.full(10, 0.5 * 0.07))


def test_stop_distance_and_recovery_of_a_pause() -> None:
    # Driving at 0.1 m/s, fault at t = 2, decelerating to rest by t = 2.5, resting until 6,
    # the fault ended at t = 5, driving again from t = 6.
    a = track([(2.0, 0.1), (0.5, 0.05), (3.5, 0.0), (2.0, 0.1)])
    m = measure_fault(a, WORLD, t_fault=2.0, t_end=5.0)
    assert m.stop_time == pytest.approx(0.5, abs=0.011)
    assert m.distance_after == pytest.approx(0.025, abs=1e-3)
    assert m.recovery_time == pytest.approx(1.0, abs=0.011)
    assert m.min_clearance is not None
    assert m.min_clearance > 0


def test_a_short_slow_spell_is_not_a_rest_and_a_robot_that_never_stops_has_none() -> None:
    a = track([(2.0, 0.1), (0.3, 0.0), (2.0, 0.1)])
    m = measure_fault(a, WORLD, t_fault=1.0)
    assert m.stop_time is None
    assert m.recovery_time == 0.0
    assert m.distance_after == pytest.approx(0.3, abs=2e-3)


def test_a_rest_reaching_the_end_of_the_track_counts_and_there_is_no_recovery() -> None:
    a = track([(2.0, 0.1), (0.4, 0.0)])
    m = measure_fault(a, WORLD, t_fault=1.5)
    assert m.stop_time == pytest.approx(0.5, abs=0.011)
    assert m.recovery_time is None
    assert REST_SPEED == 0.005


def test_field_clearance_counts_the_field_edge() -> None:
    r = WORLD.robot.radius
    c = field_clearance(WORLD, [[r + 0.01, 1.2], [r, 1.2]])
    assert c[0] == pytest.approx(0.01)
    assert c[1] == pytest.approx(0.0)


def test_no_samples_after_the_fault() -> None:
    m = measure_fault(track([(1.0, 0.1)]), WORLD, t_fault=5.0)
    assert m.stop_time is None
    assert m.min_clearance is None


def test_the_rest_at_the_goal_is_the_end_of_the_run_not_a_stop() -> None:
    a = track([(2.0, 0.1), (2.0, 0.0)])
    goal = (a[200, 1], a[200, 2])
    world = dataclasses.replace(WORLD, goal=goal)
    m = measure_fault(a, world, t_fault=1.0, goal_tolerance=0.05)
    assert m.stop_time is None
    assert measure_fault(a, world, t_fault=1.0).stop_time == pytest.approx(1.0, abs=0.011)


def test_a_track_with_a_non_finite_sample_is_measured_and_that_interval_is_motion() -> None:
    a = track([(2.0, 0.1), (2.0, 0.0)])
    a[150, 1] = np.nan
    a[160, 2] = 1e308
    m = measure_fault(a, WORLD, t_fault=1.0)
    assert m.stop_time == pytest.approx(1.0, abs=0.011)
