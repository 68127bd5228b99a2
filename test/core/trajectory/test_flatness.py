"""Flatness (Eqs. 9-12, corrected sign) against integrating the TeRK model (Eqs. 6-8)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierplan.kinematics import Pose2D, step
from hierplan.trajectory import SplineBasis, SplineTrajectory, turn_rate, wheel_speeds
from hierplan.trajectory.flatness import flat_state, heading

L = 0.1397


def _drive(tr: SplineTrajectory, sign: float, n: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    """Integrate Eqs. 6-8 with the flatness wheel speeds (midpoint hold) from the spline start."""
    T = tr.basis.horizon
    t = np.linspace(0.0, T, n + 1)
    mid = 0.5 * (t[:-1] + t[1:])
    d1, d2 = tr.local(mid, 1), tr.local(mid, 2)
    v = np.hypot(d1[:, 0], d1[:, 1])
    cross = d1[:, 0] * d2[:, 1] + sign * d1[:, 1] * d2[:, 0]
    w = cross / v**2
    ul, ur = v - 0.5 * w * L, v + 0.5 * w * L
    p0, h0 = tr.local(0.0), heading(tr.local(0.0, 1))
    pose = Pose2D(float(p0[0]), float(p0[1]), float(h0))
    out = [(pose.x, pose.y)]
    for k in range(n):
        pose = step(pose, float(ul[k]), float(ur[k]), L, T / n)
        out.append((pose.x, pose.y))
    return np.array(out), tr.local(t)


def _curvy(seed: int) -> SplineTrajectory:
    b = SplineBasis(4, 4, 3, 4.0)
    rng = np.random.default_rng(seed)
    # A forward-moving curve: increasing arc with random lateral wiggle.
    s = np.linspace(0.0, 0.6, b.n_control)
    ang = np.cumsum(rng.uniform(-0.6, 0.6, b.n_control))
    pts = np.column_stack([s * np.cos(ang * 0.5), s * np.sin(ang * 0.5)])
    pts[:, 0] += np.linspace(0, 0.4, b.n_control)
    return SplineTrajectory(b, pts)


@given(st.integers(0, 10_000))
@settings(max_examples=10)
def test_integrating_the_flat_wheel_speeds_reproduces_the_curve(seed: int) -> None:
    tr = _curvy(seed)
    d1 = tr.local(np.linspace(0, 4, 400), 1)
    if np.hypot(d1[:, 0], d1[:, 1]).min() < 0.02:
        return  # keep to curves well away from v = 0
    driven, planned = _drive(tr, sign=-1.0)
    assert np.abs(driven - planned).max() < 2e-3


def test_the_papers_plus_sign_does_not_reproduce_the_curve() -> None:
    """Guards the test above: with Eqs. 11-12 as printed the robot leaves the curve."""
    tr = _curvy(3)
    driven, planned = _drive(tr, sign=+1.0)
    assert np.abs(driven - planned).max() > 0.02


def test_straight_diagonal_line_has_no_turn() -> None:
    # x' = y' = 1, x'' = y'' = 1: the printed (+) numerator would give a turn rate of 1.
    w = turn_rate([[1.0, 1.0]], [[1.0, 1.0]])
    assert w[0] == pytest.approx(0.0)


def test_circle_gives_the_right_rates_and_wheel_speeds() -> None:
    r, v = 0.5, 0.1  # counter-clockwise circle of radius r at speed v
    ph = np.linspace(0, 2 * math.pi, 13)
    d1 = np.column_stack([-v * np.sin(ph), v * np.cos(ph)])
    d2 = np.column_stack([-(v**2 / r) * np.cos(ph), -(v**2 / r) * np.sin(ph)])
    fs = flat_state(d1, d2, L)
    np.testing.assert_allclose(fs.omega, v / r)
    np.testing.assert_allclose(fs.v, v)
    ul, ur = wheel_speeds(d1, d2, L)
    np.testing.assert_allclose(ur - ul, L * v / r)
    np.testing.assert_allclose(0.5 * (ul + ur), v)


def test_turn_rate_is_nan_at_rest() -> None:
    assert math.isnan(float(turn_rate([[0.0, 0.0]], [[1.0, 0.0]])[0]))
