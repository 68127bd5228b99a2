"""B-spline structure: control-point count, design matrices, piece support, evaluation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierplan.trajectory import SplineBasis, SplineError, SplineTrajectory


@pytest.mark.parametrize(("d", "n_pieces", "s"), [(3, 8, 3), (4, 5, 3), (2, 4, 1), (5, 3, 5)])
def test_control_point_count_is_the_papers_formula(d: int, n_pieces: int, s: int) -> None:
    b = SplineBasis(d, n_pieces, s, 4.0)
    # Paper: n = N (r - s) + s with r the order d + 1.
    assert b.n_control == n_pieces * ((d + 1) - s) + s
    assert len(b.knots) == b.n_control + d + 1


@given(st.integers(2, 5), st.integers(1, 9), st.data())
@settings(max_examples=30)
def test_design_matrices_match_scipy_evaluation(d: int, n_pieces: int, data: st.DataObject) -> None:
    s = data.draw(st.integers(1, d))
    b = SplineBasis(d, n_pieces, s, 3.0)
    rng = np.random.default_rng(n_pieces * 10 + d)
    cp = rng.normal(size=(b.n_control, 2))
    tr = SplineTrajectory(b, cp, start_time=5.0)
    t = np.linspace(0.013, 2.987, 37)  # off the breakpoints, where S^(s) may jump
    for k in range(min(s, 3) + 1):  # derivatives that exist as splines
        np.testing.assert_allclose(b.design(t, k) @ cp, tr.local(t, k), atol=1e-9)
        np.testing.assert_allclose(tr.at(t + 5.0, k), tr.local(t, k), atol=1e-12)


def test_each_piece_depends_only_on_its_support() -> None:
    b = SplineBasis(3, 6, 2, 3.0)
    for j in range(b.pieces):
        t = np.linspace(b.breakpoints[j] + 1e-6, b.breakpoints[j + 1] - 1e-6, 9)
        m = b.design(t)
        outside = [i for i in range(b.n_control) if i not in b.support(j)]
        assert np.all(np.abs(m[:, outside]) < 1e-12)
        assert len(b.support(j)) == b.degree + 1
        np.testing.assert_allclose(m.sum(axis=1), 1.0)  # partition of unity


def test_smoothness_sets_the_continuity() -> None:
    # s = 2 gives C^1: the second derivative may jump at a breakpoint, the first may not.
    b = SplineBasis(3, 4, 2, 4.0)
    cp = np.random.default_rng(1).normal(size=(b.n_control, 2))
    tr = SplineTrajectory(b, cp)
    e = 1e-7
    for tb in b.breakpoints[1:-1]:
        np.testing.assert_allclose(tr.local(tb - e, 1), tr.local(tb + e, 1), atol=1e-5)
    jumps = [np.abs(tr.local(tb - e, 2) - tr.local(tb + e, 2)).max() for tb in b.breakpoints[1:-1]]
    assert max(jumps) > 1e-3


def test_fit_reproduces_a_spline() -> None:
    b = SplineBasis()
    cp = np.random.default_rng(2).normal(size=(b.n_control, 2))
    t = np.linspace(0, b.horizon, 50)
    np.testing.assert_allclose(b.fit(t, b.design(t) @ cp), cp, atol=1e-8)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"degree": 0}, "degree"),
        ({"pieces": 0}, "pieces"),
        ({"smoothness": 4}, "smoothness"),
        ({"horizon": float("nan")}, "horizon"),
        ({"horizon": -1.0}, "horizon"),
    ],
)
def test_bad_structure_is_refused(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(SplineError, match=match):
        SplineBasis(**kwargs)  # type: ignore[arg-type]


def test_bad_control_points_are_refused() -> None:
    b = SplineBasis()
    with pytest.raises(SplineError, match="must be"):
        SplineTrajectory(b, np.zeros((3, 2)))
    cp = np.zeros((b.n_control, 2))
    cp[2, 1] = np.nan
    with pytest.raises(SplineError, match="NaN"):
        SplineTrajectory(b, cp)


def test_a_shorter_first_piece_keeps_the_grid_and_represents_the_restricted_curve() -> None:
    # A plan on [0, 4] with pieces of 0.5 s; 0.2 s later the new plan's first piece is 0.3 s
    # long, so its breakpoints fall on the same absolute grid, and the old curve restricted to
    # [0.2, 4] is exactly a spline of the new basis (no fitting error).
    old = SplineBasis(3, 8, 3, 4.0)
    new = SplineBasis(3, 8, 3, 3.8, first_piece=0.3)
    np.testing.assert_allclose(new.breakpoints[1:] + 0.2, old.breakpoints[1:], atol=1e-12)
    cp = np.random.default_rng(5).normal(size=(old.n_control, 2))
    tr = SplineTrajectory(old, cp)
    t = np.linspace(0.0, 3.8, 60)
    fit = new.fit(t, tr.local(t + 0.2))
    np.testing.assert_allclose(new.design(t) @ fit, tr.local(t + 0.2), atol=1e-9)
    assert new.piece_of(0.1) == 0
    assert new.piece_of(0.35) == 1
    with pytest.raises(SplineError, match="first_piece"):
        SplineBasis(3, 8, 3, 4.0, first_piece=5.0)


@settings(max_examples=40, deadline=None)
@given(
    d=st.integers(1, 5),
    n_pieces=st.integers(1, 6),
    data=st.data(),
)
def test_one_time_evaluates_as_the_array_form(d: int, n_pieces: int, data: st.DataObject) -> None:
    s = data.draw(st.integers(1, d))
    first = data.draw(st.one_of(st.none(), st.floats(0.05, 1.0)))
    if n_pieces == 1:
        first = None
    basis = SplineBasis(degree=d, pieces=n_pieces, smoothness=s, horizon=2.0, first_piece=first)
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    traj = SplineTrajectory(basis, rng.normal(size=(basis.n_control, 2)), start_time=1.0)
    times = [*rng.uniform(-0.5, 2.5, 20), *basis.breakpoints]
    for k in range(min(s, d) + 1):
        one = np.array([traj.local(float(t), k) for t in times])
        np.testing.assert_allclose(one, traj.local(np.array(times), k), rtol=1e-9, atol=1e-9)
