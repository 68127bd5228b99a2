"""The mid-level optimal control problem (paper Eq. 4 with the RHC cost of Sec. III.B.4).

Decision variables: the control points ``P`` (n x 2, metres) of a clamped B-spline of the flat
outputs (x, y) over the horizon ``[0, T]`` (:mod:`hierplan.trajectory.bspline`).

Cost::

    |S(T) - target|^2 / (u_max T)^2  +  w_acc * (T^2 / u_max^2) * mean_c |S''(t_c)|^2

(the paper's terminal distance to the current waypoint, normalised by the distance the robot can
cover in one horizon, plus a small acceleration term that makes the optimum unique and smooth).

Constraints:

* **initial state**: ``S(0) = p0``; the heading through the direction of the first derivative,
  ``cross(h, S'(0)) = 0`` and ``dot(h, S'(0)) = v0 in [v_min, u_max]`` with
  ``h = (cos theta, sin theta)``, both *linear* in ``P`` (hard). Continuity with the previous
  plan -- its speed and its acceleration rotated into the measured heading, which keeps the wheel
  speeds continuous between plans (the paper's noted derivative jumps) -- is a heavily weighted
  penalty by default (``continuity_weight``): as hard equalities it made ~20 % of the steps
  infeasible in narrow passages, where the fresh set assignment cannot continue the old plan
  exactly. ``continuity_weight = 0`` selects the hard equalities.
* **feasible sets** (paper Eqs. 2-3): every one of the ``d + 1`` control points of piece ``j`` lies
  in the set assigned to piece ``j``, ``A_j P_i <= b_j - margin``: linear, and by the convex-hull
  property the *whole continuous curve* is then inside the union of the sets.
* **wheel limits** through flatness at collocation points. With ``c = x' y'' - y' x''`` and
  ``v^2 = x'^2 + y'^2``, ``u_{r,l} = v +- (L/2) c / v^2``; multiplying by ``v^2 > 0`` gives the
  division-free form ``u_min v^2 <= v^3 +- (L/2) c <= u_max v^2``.
* **minimum forward speed** ``v^2 >= v_min^2`` at the collocation points.

Why a minimum speed instead of ``atan2``: the wheels cannot reverse, so the robot never needs
``v = 0`` while moving; the kinematic model (Eqs. 6-8) takes wheel speeds as inputs, so the plan
may start at ``v_min`` even when the robot is at rest. That keeps the heading ``atan2(y', x')`` and
the turn rate ``c / v^2`` defined everywhere on the horizon, with no singularity, for any initial
heading including one facing away from the goal (the robot then turns on an arc). Stopping is not
done by the OCP but by the controlled stop of :mod:`hierplan.trajectory.rhc`.

The NLP is built once per structure (spline, collocation, the padded number of set edges) as
CasADi ``nlpsol`` Functions and called with parameters, warm-started from a guess: by default
CasADi's SQP (``sqpmethod``, BFGS, DAQP) on a preconditioned copy of the problem, with IPOPT
as the fallback of every solve that does not end certified; ``solver="ipopt"`` uses IPOPT
alone. See :func:`_build` for the measured reasons.
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hierplan.geometry import ConvexPolygon
from hierplan.trajectory.bspline import SplineBasis, SplineTrajectory
from hierplan.trajectory.certificate import Certificate, certify
from hierplan.trajectory.errors import PlanInputError
from hierplan.world import Robot

__all__ = [
    "QP_SOLVERS",
    "SOLVERS",
    "FeasibleSetOCP",
    "InitialState",
    "OCPConfig",
    "OCPResult",
    "quiet",
]

FloatArray = NDArray[np.float64]

#: Solver back ends accepted by :class:`OCPConfig` (``nlpsol`` plugin names).
SOLVERS = ("sqpmethod", "ipopt")

#: QP solvers of the SQP accepted by :class:`OCPConfig` (``conic`` plugin names).
QP_SOLVERS = ("daqp", "qpoases")


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Silence C-level stdout while a solver runs (some plugins print despite their options)."""
    try:
        fd = os.dup(1)
    except OSError:  # no stdout to silence
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            try:
                yield
            finally:
                os.dup2(fd, 1)
    finally:
        os.close(fd)


@dataclass(frozen=True)
class OCPConfig:
    """Structure and tuning of the OCP.

    Attributes:
        degree, pieces, smoothness, horizon: the spline (see :class:`SplineBasis`); seconds.
        collocation: collocation points per piece for the wheel and speed constraints.
        min_speed_fraction: ``v_min = min_speed_fraction * u_max`` (see the module doc).
        wheel_margin_fraction: the collocation bounds are tightened by this fraction of
            ``u_max`` so the dense-grid certificate holds between collocation points.
        set_margin: metres kept between the control points and the set boundaries.
        accel_weight: weight of the acceleration smoothness term.
        solver: ``"sqpmethod"`` (the default: CasADi's SQP on a preconditioned problem, with
            IPOPT as the fallback of every solve that does not end certified) or ``"ipopt"``
            (IPOPT only). See :func:`_build` for why.
        qp_solver: the SQP's QP solver, ``"daqp"`` (the default) or ``"qpoases"``.
        max_iter: IPOPT iteration limit.
        sqp_max_iter: SQP iteration limit. A warm step needs 2-5 iterations; one that stops at
            the limit is followed when its plan passes the certificate (the next step goes on
            from it, as in a real-time iteration), else IPOPT takes over. The limit bounds the
            solve time of the hard steps (see :func:`_build`).
        fast_cold: with ``solver="sqpmethod"``, try the SQP on cold solves too (first plan,
            retries) before IPOPT.
        max_set_edges: the largest set edge count :meth:`FeasibleSetOCP.warm_up` builds
            structures for (larger sets get theirs at their first solve, 0.1-0.2 s inside a
            step). The inflated sets of random worlds often have 7 or 8 edges.
        continuity_weight: > 0: speed and acceleration continuity with the previous plan as a
            penalty of this weight (never makes a problem infeasible; the default); 0: as hard
            equality constraints.
    """

    degree: int = 3
    pieces: int = 8
    smoothness: int = 3
    horizon: float = 4.0
    collocation: int = 4
    min_speed_fraction: float = 0.1
    wheel_margin_fraction: float = 0.03
    set_margin: float = 1e-3
    accel_weight: float = 1e-2
    solver: str = "sqpmethod"
    qp_solver: str = "daqp"
    max_iter: int = 40
    sqp_max_iter: int = 6
    max_set_edges: int = 8
    continuity_weight: float = 10.0
    fast_cold: bool = True

    @property
    def piece_time(self) -> float:
        """Nominal duration (s) of one piece, ``T / N``."""
        return self.horizon / self.pieces

    def basis(self, phase: float = 0.0) -> SplineBasis:
        """The spline structure; with ``phase`` (s, in ``[0, T/N)``) the first piece is that much
        shorter and the horizon ends that much earlier, so the later pieces stay on the grid."""
        if phase <= 0.0:
            return SplineBasis(self.degree, self.pieces, self.smoothness, self.horizon)
        d = self.piece_time
        return SplineBasis(
            self.degree, self.pieces, self.smoothness, self.horizon - phase, first_piece=d - phase
        )

    def validate(self) -> None:
        """Raise :class:`PlanInputError` naming the first unusable field."""
        if self.solver not in SOLVERS:
            raise PlanInputError(f"solver must be one of {', '.join(SOLVERS)}, got {self.solver!r}")
        if self.qp_solver not in QP_SOLVERS:
            raise PlanInputError(
                f"qp_solver must be one of {', '.join(QP_SOLVERS)}, got {self.qp_solver!r}"
            )
        if self.smoothness < 2:
            raise PlanInputError(
                f"smoothness must be >= 2 (wheel speeds need S''), got {self.smoothness}"
            )
        if self.collocation < 1:
            raise PlanInputError(f"collocation must be >= 1, got {self.collocation}")
        if not 0.0 < self.min_speed_fraction < 0.5:
            raise PlanInputError(
                f"min_speed_fraction must be in (0, 0.5), got {self.min_speed_fraction}"
            )
        if not 0.0 <= self.wheel_margin_fraction < 0.2:
            raise PlanInputError(
                f"wheel_margin_fraction must be in [0, 0.2), got {self.wheel_margin_fraction}"
            )
        if not (math.isfinite(self.continuity_weight) and self.continuity_weight >= 0):
            raise PlanInputError(f"continuity_weight must be >= 0, got {self.continuity_weight}")
        if self.max_iter < 1 or self.sqp_max_iter < 1:
            raise PlanInputError(
                f"max_iter and sqp_max_iter must be >= 1, got {self.max_iter}, {self.sqp_max_iter}"
            )
        self.basis()  # raises SplineError on a bad spline


@dataclass(frozen=True)
class InitialState:
    """Where the new plan starts: position (m), heading (rad), and optionally the speed (m/s)
    and the planar acceleration (m/s^2) to continue from the previous plan (``None`` = free)."""

    x: float
    y: float
    theta: float
    speed: float | None = None
    accel: tuple[float, float] | None = None

    def validate(self) -> None:
        """Raise :class:`PlanInputError` on a non-finite entry."""
        vals = [self.x, self.y, self.theta]
        if self.speed is not None:
            vals.append(self.speed)
        if self.accel is not None:
            vals.extend(self.accel)
        if not all(math.isfinite(v) for v in vals):
            raise PlanInputError(f"initial state has a NaN or infinite entry: {self}")


@dataclass(frozen=True)
class OCPResult:
    """Outcome of one solve. ``trajectory`` is set only when the solver converged AND the
    certificate holds (``ok``)."""

    ok: bool
    status: str
    iterations: int
    solve_ms: float
    cost: float
    trajectory: SplineTrajectory | None
    certificate: Certificate | None
    control_points: FloatArray | None
    #: CPU time (ms) of this process during the solve: the cost without the waiting for the
    #: CPU that other processes cause on a loaded machine.
    cpu_ms: float = 0.0


class _Structure:
    """One built NLP: the CasADi solver and the index layout of its parameters and constraints."""

    def __init__(self, robot: Robot, cfg: OCPConfig, m: int, phase: float = 0.0) -> None:
        basis = cfg.basis(phase)
        self.basis = basis
        self.m = m
        self.phase = phase
        n, N = basis.n_control, basis.pieces
        umax, umin, L = robot.max_wheel_speed, robot.min_wheel_speed, robot.wheel_separation
        marg = cfg.wheel_margin_fraction * umax
        # The lower limit gets twice the margin: tight pivots (one wheel near 0) are where the
        # wheel speed dips most between collocation points.
        hi, lo = umax - marg, umin + 2.0 * marg
        vmin = cfg.min_speed_fraction * umax
        # Collocation: t = 0 (where a free initial acceleration could otherwise hide a sharp
        # turn) and ``collocation`` evenly spaced points in every piece up to its end.
        frac = np.arange(1, cfg.collocation + 1) / cfg.collocation
        tc = np.concatenate(
            [
                [0.0],
                *[
                    basis.breakpoints[j] + frac * (basis.breakpoints[j + 1] - basis.breakpoints[j])
                    for j in range(N)
                ],
            ]
        )
        self.tc = tc
        #: Held around every call of this structure's solvers: CasADi functions keep working
        #: memory per object, and a structure is shared by every OCP of the process.
        self.lock = threading.Lock()
        #: Whether :meth:`FeasibleSetOCP.warm_up` has called its solvers once.
        self.primed = False
        M1, M2 = ca.DM(basis.design(tc, 1)), ca.DM(basis.design(tc, 2))
        X = ca.SX.sym("P", n, 2)
        p0, h, tgt, acc = (ca.SX.sym(s, 2) for s in ("p0", "h", "target", "acc"))
        A = ca.SX.sym("A", N * m, 2)
        b = ca.SX.sym("b", N * m)
        d1, d2 = ca.mtimes(M1, X), ca.mtimes(M2, X)
        v2 = d1[:, 0] ** 2 + d1[:, 1] ** 2
        cr = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        v3 = v2**1.5
        s3, s2 = 1.0 / umax**3, 1.0 / umax**2
        # At t = 0 the true limits: with continuity the start is fixed by the previous plan,
        # which the certificate checked against the true limits, not the tightened ones.
        hv, lv = np.full(len(tc), hi), np.full(len(tc), lo)
        hv[0], lv[0] = umax, umin
        hi_c, lo_c = ca.DM(hv), ca.DM(lv)
        g: list[Any] = [
            (v3 + 0.5 * L * cr - hi_c * v2) * s3,  # right wheel <= max
            (lo_c * v2 - v3 - 0.5 * L * cr) * s3,  # right wheel >= min
            (v3 - 0.5 * L * cr - hi_c * v2) * s3,  # left wheel <= max
            (lo_c * v2 - v3 + 0.5 * L * cr) * s3,  # left wheel >= min
            (vmin**2 - v2) * s2,  # minimum forward speed
        ]
        for j in range(N):
            Aj, bj = A[j * m : (j + 1) * m, :], b[j * m : (j + 1) * m]
            for i in basis.support(j):
                g.append(ca.mtimes(Aj, X[i, :].T) - bj)
        n_ineq = int(sum(gi.shape[0] for gi in g))
        s10 = ca.mtimes(ca.DM(basis.design([0.0], 1)), X).T
        s20 = ca.mtimes(ca.DM(basis.design([0.0], 2)), X).T
        g.append(h[0] * s10[1] - h[1] * s10[0])  # velocity parallel to the heading
        g.append(h[0] * s10[0] + h[1] * s10[1])  # ... and forward: the speed v0
        g.append(s20 - acc)  # acceleration continuity (bounds switch it on or off)
        G = ca.vertcat(*g)
        ST = ca.mtimes(ca.DM(basis.design([basis.horizon])), X).T
        reach = umax * cfg.horizon
        f = ca.sumsqr(ST - tgt) / reach**2 + cfg.accel_weight * ca.sumsqr(d2) / len(tc) * (
            cfg.horizon**2 / umax**2
        )
        # Soft continuity with the previous plan (weight wc; 0 when the bounds make it hard or
        # there is no previous plan): speed and acceleration at t = 0, normalised by u_max and
        # by the acceleration that reaches u_max within one piece.
        vprev, wc = ca.SX.sym("vprev"), ca.SX.sym("wc")
        acc_scale = umax / (cfg.horizon / N)
        v0 = h[0] * s10[0] + h[1] * s10[1]
        f = f + wc * ((v0 - vprev) ** 2 / umax**2 + ca.sumsqr(s20 - acc) / acc_scale**2)
        P = ca.vertcat(p0, h, tgt, acc, vprev, wc, ca.vec(A), b)
        #: ``S(T) = end_row @ P``: the terminal point, for the reported cost-to-go.
        self.end_row = basis.design([basis.horizon])[0]
        x = ca.vec(X)  # column-major: all x coordinates, then all y
        nlp = {"x": x, "p": P, "f": f, "g": G}
        # IPOPT (cold options) is always built: it is the solver of ``solver="ipopt"`` cold
        # solves and the fallback of every failed SQP solve, since its restoration phase copes
        # with a poor guess or an inconsistent linearisation.
        self.solver = _build(nlp, "ipopt", cfg.max_iter, warm=False)
        self.scale: FloatArray | None = None
        if cfg.solver == "ipopt":
            self.warm_solver = _build(nlp, "ipopt", cfg.max_iter, warm=True)
        else:
            # The SQP works on the free control points (P0 is the measured position),
            # preconditioned so that the cost Hessian is the identity: its quasi-Newton
            # Hessian starts from the identity at every call, which is then the right curvature
            # instead of one off by orders of magnitude (many fewer iterations).
            fg = ca.Function("fg", [x, P], [f, G])
            hess = ca.Function("hf", [x, P], [ca.hessian(f, x)[0]])
            free = [i for i in range(2 * n) if i not in (0, n)]
            hf = np.zeros((2 * n, 2 * n))
            for hx in ((1.0, 0.0), (0.0, 1.0)):
                pv = np.zeros(P.shape[0])
                pv[2:4] = hx
                pv[9] = cfg.continuity_weight
                hf += 0.5 * np.asarray(hess(np.zeros(2 * n), pv))
            w, V = np.linalg.eigh(hf[np.ix_(free, free)])
            w = np.maximum(w, 1e-4 * float(w.max()))
            self.scale = (V / np.sqrt(w)) @ V.T  # x_free = scale @ z
            self.unscale = (V * np.sqrt(w)) @ V.T
            self.free = np.array(free)
            z = ca.SX.sym("z", len(free))
            xf = ca.mtimes(ca.DM(self.scale), z)
            xfull = ca.vertcat(P[0], xf[: n - 1], P[1], xf[n - 1 :])
            f2, g2 = fg(xfull, P)
            self.warm_solver = _build(
                {"x": z, "p": P, "f": f2, "g": g2},
                cfg.solver,
                cfg.sqp_max_iter,
                warm=True,
                qpsol=cfg.qp_solver,
            )
        self.n, self.N, self.n_ineq, self.ng = n, N, n_ineq, int(G.shape[0])
        self.vmin, self.umax = vmin, umax
        # Distance from P0 to P1 at full speed: S'(0) = d (P1 - P0) / (t_{d+1} - t_1).
        kn = basis.knots
        self.step1 = (kn[basis.degree + 1] - kn[1]) / basis.degree * umax


#: The built structures of this process, by (robot, configuration, edge count, phase in ms).
_SHARED: dict[tuple[Robot, OCPConfig, int, int], _Structure] = {}
_SHARED_LOCK = threading.Lock()

#: Solver return codes whose point is used if (and only if) it passes the certificate.
_USABLE = (
    "Search_Direction_Becomes_Too_Small",
    "Maximum_Iterations_Exceeded",
    "Solved_To_Acceptable_Level",
)


def _build(nlp: dict[str, Any], solver: str, max_iter: int, warm: bool, qpsol: str = "daqp") -> Any:
    """A CasADi ``nlpsol`` for ``nlp`` with the solver's prints silenced.

    ``"sqpmethod"`` is CasADi's SQP with a BFGS Hessian (always positive definite, so no
    convexification of the indefinite Lagrangian is needed) and a dense active-set QP solver,
    ``qpsol``. It is called on the preconditioned problem of :class:`_Structure` (cost Hessian =
    identity, where BFGS starts), so a warm receding-horizon step takes 2-5 iterations; IPOPT
    needs 7-15 iterations and several milliseconds of fixed overhead per call (measured in
    bench_trajectory).

    The QP solver decides the slow steps (``python -m bench.bench_trajectory --qp-compare``:
    the offline closed loop over the paper world and five random 6-obstacle worlds, CPU per
    step; every goal reached, no failed step and no IPOPT fallback in any variant): qpOASES with
    20 SQP iterations p50 3.4 / p99 18.9 / max 44.5 ms (a hard step can take 6 ms per
    iteration: qpOASES' warm-started working set has to change a lot), with 10 no better; DAQP
    with 20: 2.6 / 12.5 / 14.9 ms; DAQP with 6: 2.8 / 5.0 ms. OSQP and qrqp did not converge
    reliably, proxqp and HiGHS were about 10x slower, and HPIPM's interface does not take this
    constraint structure.
    """
    if solver == "ipopt":
        # A loose tolerance and the adaptive barrier update: about 40 % less CPU per step on
        # the paper world and random-6-101 (p50 31 -> 18 ms), no failed step more. Safety does
        # not rest on the tolerance: every plan is certified on a dense grid (set margins,
        # wheel limits) before it is followed.
        ip: dict[str, Any] = {
            "print_level": 0,
            "sb": "yes",
            "max_iter": max_iter,
            "tol": 1e-4,
            "acceptable_tol": 1e-3,
            "acceptable_iter": 3,
            "mu_strategy": "adaptive",
        }
        if warm:
            ip.update(
                {
                    "warm_start_init_point": "yes",
                    "mu_init": 1e-4,
                    "warm_start_bound_push": 1e-6,
                    "warm_start_mult_bound_push": 1e-6,
                }
            )
        opts: dict[str, Any] = {
            "expand": True,
            "print_time": False,
            "error_on_fail": False,
            "ipopt": ip,
        }
    else:
        opts = {
            "expand": True,
            "print_time": False,
            "show_eval_warnings": False,
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "error_on_fail": False,
            "max_iter": max_iter,
            "hessian_approximation": "limited-memory",
            # Elastic mode (a relaxed QP when the linearisation is inconsistent) cost time on
            # every step and rescued none in the benchmark; IPOPT is the fallback instead.
            "elastic_mode": False,
            # Feasibility tight, optimality loose: the plan is re-solved every period, and
            # what makes it safe is the certificate, not the last digit of the cost.
            "tol_pr": 1e-7,
            "tol_du": 1e-3,
            "qpsol": qpsol,
            "qpsol_options": (
                {"printLevel": "none", "error_on_fail": False}
                if qpsol == "qpoases"
                else {"error_on_fail": False}
            ),
        }
    with quiet():  # qpOASES prints a banner when it is created
        return ca.nlpsol("ocp", solver, nlp, opts)


class FeasibleSetOCP:
    """The feasible-set OCP for one robot; solvers are built lazily and cached per structure.

    Raises:
        PlanInputError: (constructor) an unusable :class:`OCPConfig`.
    """

    def __init__(self, robot: Robot, config: OCPConfig | None = None) -> None:
        self.robot = robot
        self.config = config or OCPConfig()
        self.config.validate()
        self.basis = self.config.basis()
        self._duals: dict[tuple[int, bool], tuple[Any, Any]] = {}
        self._bounds: dict[tuple[bytes, bytes], tuple[Any, Any]] = {}
        #: The phases (s) :meth:`warm_up` builds: a receding-horizon planner sets the phases
        #: of its time grid here.
        self.phases: tuple[float, ...] = (0.0,)

    def phase_basis(self, phase: float) -> SplineBasis:
        """The spline of a solve at ``phase`` (s): see :meth:`OCPConfig.basis`."""
        return self.config.basis(phase)

    def structure(self, max_edges: int, phase: float = 0.0) -> _Structure:
        """The built NLP for sets of up to ``max_edges`` edges and the given phase (s, rounded
        to 1 ms); each is built once and cached. The edge count is rounded up to an even
        number (at least 4): triangles share the quadrilaterals' structure through padding
        rows, which halves the structures a run needs (each costs ~0.1-0.2 s to build).
        Structures are shared by every OCP of the process with an equal robot and
        configuration (a sweep's runs, a node's restarts): they hold no state of a run."""
        m = max(4, max_edges + max_edges % 2)
        ms = round(phase * 1000)
        key = (self.robot, self.config, m, ms)
        with _SHARED_LOCK:
            st = _SHARED.get(key)
            if st is None:
                st = _SHARED[key] = _Structure(self.robot, self.config, m, ms / 1000)
        return st

    def warm_up(self) -> None:
        """Build the structures of every phase in :attr:`phases` for every edge count up to
        ``max_set_edges`` now (~0.1-0.2 s each; 15 with the defaults), so that no solve of a
        run pays for one."""
        for edges in range(4, max(4, self.config.max_set_edges) + 1, 2):
            for phase in self.phases:
                st = self.structure(edges, phase)
                if not st.primed:
                    self._prime(st)
                    st.primed = True

    def _prime(self, st: _Structure) -> None:
        """Call each solver of ``st`` once on a trivial problem (straight ahead at half speed,
        no sets): CasADi and the solvers allocate their working memory at the first call,
        which cost 10-30 ms -- a step's whole budget -- when it happened during a run."""
        t = np.linspace(0.0, st.basis.horizon, 4 * st.n)
        guess = st.basis.fit(t, np.column_stack([0.5 * st.umax * t, np.zeros_like(t)]))
        free = ConvexPolygon.from_vertices([[-1.0, -1.0], [2.0, -1.0], [2.0, 1.0], [-1.0, 1.0]])
        state = InitialState(0.0, 0.0, 0.0)
        target = guess[-1]
        sets = [free] * st.N
        for warm in (False, True):
            self.solve(state, target, sets, guess, warm=warm, phase=st.phase)
        if self.config.solver != "ipopt":  # the SQP's fallback
            self.solve(state, target, sets, guess, phase=st.phase, backend="ipopt")
        self._duals.clear()  # the trivial problem's multipliers are no start for a real one

    def solve(
        self,
        state: InitialState,
        target: ArrayLike,
        piece_sets: Sequence[ConvexPolygon],
        guess: FloatArray,
        start_time: float = 0.0,
        warm: bool = False,
        phase: float = 0.0,
        backend: str | None = None,
    ) -> OCPResult:
        """Solve from ``state`` towards ``target`` (m) with piece ``j`` inside ``piece_sets[j]``.

        ``phase`` (s) shortens the first piece (see :meth:`OCPConfig.basis`). ``guess``
        (n x 2) is the initial point (e.g. the previous plan shifted by one period);
        with ``warm`` the multipliers of the last successful solve of the same structure are
        reused and the barrier starts small (a receding-horizon step).
        The result is ``ok`` only when the solver converged and :func:`certify` accepts the
        trajectory on a dense grid. Solver failure is reported in the result, never raised.

        ``backend="ipopt"`` forces IPOPT (cold options) for this solve whatever
        ``config.solver`` says; ``"sqpmethod"`` runs the configured SQP without its IPOPT
        fallback (a caller with other variants to try first); ``None`` follows the
        configuration.

        Raises:
            PlanInputError: NaN in the state, target or guess; wrong number of sets; an unknown
                ``backend``.
        """
        if backend not in (None, *SOLVERS):
            raise PlanInputError(f"backend must be one of {', '.join(SOLVERS)}, got {backend!r}")
        state.validate()
        cfg = self.config
        st = self.structure(max(len(s.b) for s in piece_sets), phase) if piece_sets else None
        basis = st.basis if st is not None else self.basis
        tgt = np.asarray(target, dtype=np.float64)
        if tgt.shape != (2,) or not np.all(np.isfinite(tgt)):
            raise PlanInputError(f"target must be two finite numbers, got {target!r}")
        if len(piece_sets) != basis.pieces:
            raise PlanInputError(
                f"need one feasible set per piece ({basis.pieces}), got {len(piece_sets)}"
            )
        guess = np.asarray(guess, dtype=np.float64)
        if guess.shape != (basis.n_control, 2) or not np.all(np.isfinite(guess)):
            raise PlanInputError(
                f"guess must be finite control points of shape ({basis.n_control}, 2)"
            )
        assert st is not None
        m = st.m
        p0 = np.array([state.x, state.y])
        h = np.array([math.cos(state.theta), math.sin(state.theta)])
        A = np.zeros((st.N * m, 2))
        b = np.ones(st.N * m)  # padding rows read 0 <= 1
        for j, s in enumerate(piece_sets):
            k = len(s.b)
            A[j * m : j * m + k] = s.A
            bj = s.b - cfg.set_margin
            if j == 0:
                # The robot may sit on or a hair outside its set (integration, noise): on the
                # edges it touches, let the first piece start where the robot is and leave it
                # along its heading for one control-point step, instead of declaring the
                # problem infeasible.
                ap = s.A @ p0
                touch = ap > bj
                bj = np.where(touch, ap + np.maximum(s.A @ h, 0.0) * st.step1 + 1e-6, bj)
            b[j * m : j * m + k] = bj
        acc = np.zeros(2) if state.accel is None else np.asarray(state.accel, dtype=np.float64)
        soft = cfg.continuity_weight > 0
        vprev = 0.0 if state.speed is None else float(np.clip(state.speed, st.vmin, st.umax))
        wc = cfg.continuity_weight if (soft and state.speed is not None) else 0.0
        p = np.concatenate([p0, h, tgt, acc, [vprev, wc], A.T.ravel(), b])
        lbg = np.full(st.ng, -np.inf)
        ubg = np.zeros(st.ng)
        i0 = st.n_ineq
        lbg[i0] = ubg[i0] = 0.0
        if state.speed is None or soft:
            lbg[i0 + 1], ubg[i0 + 1] = st.vmin, st.umax
        else:
            lbg[i0 + 1] = ubg[i0 + 1] = vprev
        if state.accel is None or soft:
            lbg[i0 + 2 :], ubg[i0 + 2 :] = -np.inf, np.inf
        else:
            lbg[i0 + 2 :] = ubg[i0 + 2 :] = 0.0
        n = st.n
        lbx = np.full(2 * n, -np.inf)
        ubx = np.full(2 * n, np.inf)
        lbx[0] = ubx[0] = p0[0]
        lbx[n] = ubx[n] = p0[1]
        x0 = guess.T.ravel().copy()
        x0[0], x0[n] = p0
        # The constraint bounds take a handful of patterns: convert each to a CasADi matrix once
        # (the conversion of a few hundred numbers costs more than a warm SQP iteration).
        key = (lbg.tobytes(), ubg.tobytes())
        bounds = self._bounds.get(key)
        if bounds is None:
            bounds = self._bounds[key] = (ca.DM(lbg), ca.DM(ubg))
        args: dict[str, Any] = {
            "x0": x0,
            "p": p,
            "lbg": bounds[0],
            "ubg": bounds[1],
            "lbx": lbx,
            "ubx": ubx,
        }
        forced = backend == "ipopt" and cfg.solver != "ipopt"
        fast = not forced and cfg.solver != "ipopt" and (warm or cfg.fast_cold)
        solver = st.solver if forced else (st.warm_solver if warm or fast else st.solver)
        if warm and not forced:
            # The phases of one edge count share the constraint layout: the multipliers of the
            # previous step (whatever its phase) are the best start.
            duals = self._duals.get((st.m, fast))
            if duals is not None:
                args["lam_x0"], args["lam_g0"] = duals
        if fast and st.scale is not None:
            fargs = dict(args)
            fargs["x0"] = st.unscale @ x0[st.free]
            del fargs["lbx"], fargs["ubx"]
            res = self._run(st, solver, fargs, fast, piece_sets, state, start_time)
        else:
            res = self._run(st, solver, args, fast, piece_sets, state, start_time)
        if fast and not res.ok and backend != "sqpmethod":
            # IPOPT as the fallback of the fast solver: its restoration phase copes with what
            # the SQP cannot (an inconsistent linearisation, a poor start).
            args.pop("lam_x0", None)
            args.pop("lam_g0", None)
            res2 = self._run(st, st.solver, args, False, piece_sets, state, start_time)
            res = replace(
                res2,
                status=f"{res2.status} (IPOPT, after the SQP: {res.status})",
                iterations=res.iterations + res2.iterations,
                solve_ms=res.solve_ms + res2.solve_ms,
                cpu_ms=res.cpu_ms + res2.cpu_ms,
            )
        return res

    def _run(
        self,
        st: _Structure,
        solver: Any,
        args: dict[str, Any],
        fast: bool,
        piece_sets: Sequence[ConvexPolygon],
        state: InitialState,
        start_time: float,
    ) -> OCPResult:
        """One solver call and the certificate of its result (timed together)."""
        n, p = st.n, args["p"]
        t0, c0 = time.perf_counter(), time.process_time()
        with st.lock, quiet():
            sol = solver(**args)
            try:
                stats = solver.stats()
            except RuntimeError:  # some plugins fail to report a status string on error
                stats = {"return_status": "no status", "success": False}
        status = str(stats.get("return_status", "unknown"))
        iters = int(stats.get("iter_count", -1))
        xs = np.asarray(sol["x"], dtype=np.float64).ravel()
        if fast and st.scale is not None:
            full = np.empty(2 * n)
            full[[0, n]] = p[0:2]
            full[st.free] = st.scale @ xs
            xs = full
        cp = xs.reshape(2, n).T.copy()
        cost = float(np.sum((st.end_row @ cp - p[4:6]) ** 2))
        # The certificate below is what makes a plan safe to follow; an SQP run that stopped on
        # a too-small step or the iteration limit is still used when the certificate holds.
        usable = bool(stats.get("success", False)) or status in _USABLE
        if not usable or not np.all(np.isfinite(cp)):
            ms, cpu = (time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3
            return OCPResult(False, status, iters, ms, cost, None, None, cp, cpu)
        self._duals[(st.m, fast)] = (sol["lam_x"], sol["lam_g"])
        traj = SplineTrajectory(st.basis, cp, start_time)
        cert = certify(traj, piece_sets, self.robot, state=state, tol=1e-6)
        ms, cpu = (time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3
        if not cert.ok:
            return OCPResult(
                False, f"certificate: {cert.reason}", iters, ms, cost, None, cert, cp, cpu
            )
        return OCPResult(True, status, iters, ms, cost, traj, cert, cp, cpu)
