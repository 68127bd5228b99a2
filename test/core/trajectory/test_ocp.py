"""The feasible-set OCP: start from rest with any heading, the convex-hull certificate, wheel
limits on a dense grid, and infeasible problems reported (not raised)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hierplan.geometry import ConvexPolygon
from hierplan.trajectory import (
    SOLVERS,
    FeasibleSetOCP,
    InitialState,
    OCPConfig,
    PlanInputError,
    SplineTrajectory,
    certify,
    rollout_guess,
)
from hierplan.trajectory.flatness import wheel_speeds
from hierplan.world import Robot
from test.core.trajectory.worlds import L_SETS, box

ROBOT = Robot()


@pytest.fixture(scope="module", params=SOLVERS)
def ocp(request: pytest.FixtureRequest) -> FeasibleSetOCP:
    """The OCP with each solver back end: every guarantee must hold for both."""
    return FeasibleSetOCP(ROBOT, OCPConfig(solver=request.param))


def _solve(ocp: FeasibleSetOCP, theta: float, sets: list | None = None, target=(1.75, 1.5)):  # type: ignore[no-untyped-def]
    state = InitialState(0.3, 0.3, theta)
    guess = rollout_guess(ocp.basis, ROBOT, (0.3, 0.3, theta), [target])
    piece_sets = sets if sets is not None else [L_SETS[0]] * ocp.basis.pieces
    return ocp.solve(state, target, piece_sets, guess)


def _dense_check(traj: SplineTrajectory, piece_sets: list) -> None:  # type: ignore[type-arg]
    b = traj.basis
    for j, s in enumerate(piece_sets):
        t = np.linspace(b.breakpoints[j], b.breakpoints[j + 1], 200)
        xy = traj.local(t)
        assert np.all(xy @ s.A.T <= s.b + 1e-9), f"piece {j} leaves its set"
    t = np.linspace(0, b.horizon, 2000)
    ul, ur = wheel_speeds(traj.local(t, 1), traj.local(t, 2), ROBOT.wheel_separation)
    for u in (ul, ur):
        assert np.all(u >= ROBOT.min_wheel_speed - 1e-6)
        assert np.all(u <= ROBOT.max_wheel_speed + 1e-6)


@pytest.mark.parametrize("theta", [0.0, math.pi / 2, math.pi, -2.5, 2.0])
def test_start_from_rest_with_any_heading(ocp: FeasibleSetOCP, theta: float) -> None:
    res = _solve(ocp, theta)
    assert res.ok, res.status
    assert res.trajectory is not None
    tr = res.trajectory
    np.testing.assert_allclose(tr.local(0.0), [0.3, 0.3], atol=1e-6)
    d1 = tr.local(0.0, 1)
    assert math.remainder(math.atan2(d1[1], d1[0]) - theta, 2 * math.pi) == pytest.approx(
        0.0, abs=1e-4
    )
    _dense_check(tr, [L_SETS[0]] * ocp.basis.pieces)
    # It makes progress towards the target even when it starts facing away.
    assert np.hypot(*(tr.local(tr.basis.horizon) - [1.75, 0.5])) < np.hypot(1.45, 0.2)


def test_pieces_cross_from_one_set_into_the_next(ocp: FeasibleSetOCP) -> None:
    # Start near the corner so that the later pieces can be assigned the vertical set.
    state = InitialState(1.5, 0.3, 0.0)
    sets = [L_SETS[0]] * 3 + [L_SETS[1]] * 5
    guess = rollout_guess(ocp.basis, ROBOT, (1.5, 0.3, 0.0), [(1.75, 0.3), (1.75, 1.5)])
    res = ocp.solve(state, (1.75, 1.5), sets, guess)
    assert res.ok, res.status
    assert res.trajectory is not None
    _dense_check(res.trajectory, sets)
    assert res.trajectory.local(4.0)[1] > 0.6  # really went up the vertical leg


def test_infeasible_sets_are_reported_not_raised(ocp: FeasibleSetOCP) -> None:
    far = box(3.0, 3.2, 3.0, 3.2)  # disjoint from the start's set
    res = _solve(ocp, 0.0, sets=[L_SETS[0]] + [far] * 7)
    assert not res.ok
    assert res.trajectory is None


def test_certificate_rejects_a_curve_outside_its_set(ocp: FeasibleSetOCP) -> None:
    res = _solve(ocp, 0.0)
    assert res.trajectory is not None
    tight = box(0.1, 0.6, 0.1, 0.5)  # the solved curve runs beyond x = 0.6
    cert = certify(res.trajectory, [tight] * ocp.basis.pieces, ROBOT)
    assert not cert.ok
    assert "outside" in cert.reason or "leaves" in cert.reason


def test_certificate_rejects_wheel_speeds_above_the_limit(ocp: FeasibleSetOCP) -> None:
    res = _solve(ocp, 0.0)
    assert res.trajectory is not None
    slow = Robot(max_wheel_speed=0.05)
    cert = certify(res.trajectory, [L_SETS[0]] * ocp.basis.pieces, slow)
    assert not cert.ok
    assert "above the maximum" in cert.reason


def test_bad_inputs_raise(ocp: FeasibleSetOCP) -> None:
    guess = np.zeros((ocp.basis.n_control, 2))
    with pytest.raises(PlanInputError, match="NaN"):
        ocp.solve(InitialState(float("nan"), 0, 0), (1, 1), [L_SETS[0]] * 8, guess)
    with pytest.raises(PlanInputError, match="one feasible set per piece"):
        ocp.solve(InitialState(0.3, 0.3, 0), (1, 1), [L_SETS[0]], guess)
    with pytest.raises(PlanInputError, match="target"):
        ocp.solve(InitialState(0.3, 0.3, 0), (1, float("inf")), [L_SETS[0]] * 8, guess)
    with pytest.raises(PlanInputError, match="solver"):
        FeasibleSetOCP(ROBOT, OCPConfig(solver="snopt"))
    with pytest.raises(PlanInputError, match="qp_solver"):
        FeasibleSetOCP(ROBOT, OCPConfig(qp_solver="gurobi"))
    with pytest.raises(PlanInputError, match="sqp_max_iter"):
        FeasibleSetOCP(ROBOT, OCPConfig(sqp_max_iter=0))


@pytest.mark.parametrize("qp_solver", ["daqp", "qpoases"])
def test_sqp_and_ipopt_find_the_same_plan(qp_solver: str) -> None:
    # The SQP runs on a preconditioned copy of the problem; it must be the same problem. (Cold
    # solves get enough iterations here to converge: the limit is for warm steps.)
    sqp = FeasibleSetOCP(
        ROBOT, OCPConfig(solver="sqpmethod", qp_solver=qp_solver, sqp_max_iter=30, fast_cold=True)
    )
    ipopt = FeasibleSetOCP(ROBOT, OCPConfig(solver="ipopt"))
    for theta in (0.0, 2.0):
        a, b = _solve(sqp, theta), _solve(ipopt, theta)
        assert a.ok, a.status
        assert b.ok, b.status
        assert "IPOPT" not in a.status  # solved by the SQP itself, not by the fallback
        assert a.trajectory is not None
        assert b.trajectory is not None
        end_a = a.trajectory.local(a.trajectory.basis.horizon)
        end_b = b.trajectory.local(b.trajectory.basis.horizon)
        np.testing.assert_allclose(end_a, end_b, atol=0.02)
        assert a.cost == pytest.approx(b.cost, rel=0.02, abs=1e-4)


def test_a_failed_sqp_solve_falls_back_to_ipopt() -> None:
    # One SQP iteration from a rough rollout cannot satisfy the wheel limits on the dense grid
    # at a sharp turn from rest: the certificate rejects it and IPOPT takes over.
    ocp = FeasibleSetOCP(ROBOT, OCPConfig(solver="sqpmethod", sqp_max_iter=1))
    res = _solve(ocp, math.pi)
    assert "IPOPT, after the SQP" in res.status, res.status
    assert res.ok, res.status
    assert res.trajectory is not None
    _dense_check(res.trajectory, [L_SETS[0]] * ocp.basis.pieces)


def test_structures_are_shared_by_edge_count_buckets_and_cover_the_rhc_phases() -> None:
    from hierplan.trajectory import RecedingHorizonPlanner, RHCConfig

    planner = RecedingHorizonPlanner(ROBOT, RHCConfig(period=0.1))
    ocp = planner.ocp
    np.testing.assert_allclose(ocp.phases, [0.0, 0.1, 0.2, 0.3, 0.4])
    # Triangles use the quadrilaterals' structure (padding rows), pentagons the hexagons'.
    assert ocp.structure(3, 0.2) is ocp.structure(4, 0.2)
    assert ocp.structure(5, 0.0) is ocp.structure(6, 0.0)
    assert ocp.structure(4, 0.0) is not ocp.structure(6, 0.0)
    # A triangle set is solved correctly through the padded structure.
    tri = ConvexPolygon.from_vertices([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    guess = rollout_guess(ocp.basis, ROBOT, (0.3, 0.3, 0.0), [(1.0, 0.5)])
    res = ocp.solve(InitialState(0.3, 0.3, 0.0), (1.0, 0.5), [tri] * ocp.basis.pieces, guess)
    assert res.ok, res.status
    assert res.trajectory is not None
    _dense_check(res.trajectory, [tri] * ocp.basis.pieces)


def test_ocps_of_one_robot_and_configuration_share_structures_and_solve_alike() -> None:
    cfg = OCPConfig()
    a, b = FeasibleSetOCP(ROBOT, cfg), FeasibleSetOCP(ROBOT, cfg)
    assert a.structure(4, 0.1) is b.structure(4, 0.1)
    other = FeasibleSetOCP(Robot(max_wheel_speed=0.1), cfg)
    assert other.structure(4, 0.1) is not a.structure(4, 0.1)
    # A shared structure carries no state of a run: the second OCP's cold solve is the first's.
    ra, rb = _solve(a, 0.5), _solve(b, 0.5)
    assert ra.ok, ra.status
    assert rb.ok, rb.status
    assert ra.control_points is not None
    assert rb.control_points is not None
    np.testing.assert_allclose(ra.control_points, rb.control_points, atol=1e-9)
