"""Exact arc integration of the TeRK model agrees with fine Euler integration of Eqs. 6-8."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hierplan.kinematics import Pose2D, body_rates, step, wheel_speeds

L = 5.5 * 0.0254


@given(
    st.floats(0.0, 0.1524),
    st.floats(0.0, 0.1524),
    st.floats(-math.pi, math.pi),
    st.floats(0.01, 2.0),
)
def test_exact_step_matches_fine_euler(vl: float, vr: float, th: float, dt: float) -> None:
    p = Pose2D(1.0, 2.0, th)
    q = step(p, vl, vr, L, dt)
    x, y, t = p.x, p.y, p.theta
    n = 20000
    h = dt / n
    v, w = body_rates(vl, vr, L)
    for _ in range(n):
        x += v * math.cos(t) * h
        y += v * math.sin(t) * h
        t += w * h
    assert q.x == pytest.approx(x, abs=1e-5)
    assert q.y == pytest.approx(y, abs=1e-5)
    assert math.cos(q.theta) == pytest.approx(math.cos(t), abs=1e-5)
    assert math.sin(q.theta) == pytest.approx(math.sin(t), abs=1e-5)


def test_spin_in_place_and_wheel_speed_inverse() -> None:
    q = step(Pose2D(0, 0, 0), -0.1, 0.1, L, 1.0)
    assert (q.x, q.y) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert q.theta == pytest.approx(2 * 0.1 / L)
    vl, vr = wheel_speeds(0.12, 0.3, L)
    assert body_rates(vl, vr, L) == pytest.approx((0.12, 0.3))
