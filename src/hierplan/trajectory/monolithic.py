"""The baseline the paper argues against: one OCP with every obstacle as nonlinear constraints.

Same spline, cost (with the same soft continuity with the previous plan), initial conditions
and wheel constraints as :class:`~hierplan.trajectory.ocp.FeasibleSetOCP`, but no feasible
sets. Instead, for every obstacle ``o`` and every piece ``j`` a separating line
``a_oj . p = c_oj`` (three more decision variables) with ``|a_oj| <= 1``, every obstacle vertex
on one side (``a . v <= c``) and every control point of the piece at least the robot radius on
the other (``a . P_i >= c + r``). By the convex-hull property the whole piece then keeps the
robot radius from the obstacle, so this is exactly as safe as the feasible-set formulation --
with ``3 N n_obs`` extra variables and ``N n_obs (d + 2 + vertices)`` extra bilinear
constraints. The field boundary (shrunk by the radius) bounds the control points.

For the receding-horizon loop, :class:`MonolithicPlanner` is the
:class:`~hierplan.trajectory.rhc.RecedingHorizonPlanner` with this OCP in place of the
feasible-set OCP (same loop, same targets, guesses, continuity and failure handling); a warm
step starts from the previous plan shifted (the loop's guess), the previous separating lines
moved with their grid interval, and optionally the previous multipliers.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hierplan.geometry import ConvexPolygon
from hierplan.trajectory.bspline import SplineTrajectory
from hierplan.trajectory.certificate import certify
from hierplan.trajectory.errors import PlanInputError
from hierplan.trajectory.ocp import (
    SOLVERS,
    FeasibleSetOCP,
    InitialState,
    OCPConfig,
    OCPResult,
    _build,
    quiet,
)
from hierplan.trajectory.rhc import RecedingHorizonPlanner, RHCConfig
from hierplan.world import World

__all__ = ["MonolithicOCP", "MonolithicPlanner", "MonolithicResult", "obstacle_clearance"]

FloatArray = NDArray[np.float64]

#: Solver return codes whose point is used if (and only if) it passes the certificate.
_USABLE = (
    "Search_Direction_Becomes_Too_Small",
    "Maximum_Iterations_Exceeded",
    "Solved_To_Acceptable_Level",
)

#: How much closer than the radius (m) the robot may already stand to an obstacle for piece 0
#: to start there (integration and pose noise in the loop); a start closer still is infeasible.
_START_SLACK = 5e-3


@dataclass(frozen=True)
class MonolithicResult:
    """Outcome of one monolithic solve; ``ok`` requires convergence and the certificate
    (wheel limits, start, and every piece separated from every obstacle by the robot radius),
    ``min_clearance`` is the smallest obstacle distance of 400 dense samples."""

    ok: bool
    status: str
    iterations: int
    solve_ms: float
    cpu_ms: float
    trajectory: SplineTrajectory | None
    min_clearance: float


def obstacle_clearance(world: World, xy: ArrayLike) -> float:
    """Smallest Euclidean distance (m) from the points ``xy`` (k x 2) to any obstacle of
    ``world`` (negative inside one); ``inf`` without obstacles."""
    q = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    return min((-float(poly.margins(q).max()) for poly in world.obstacles), default=math.inf)


class _MonoStructure:
    """The monolithic NLP for one phase of the time grid (see :meth:`OCPConfig.basis`)."""

    def __init__(self, world: World, cfg: OCPConfig, phase: float, solver: str) -> None:
        robot = world.robot
        basis = self.basis = cfg.basis(phase)
        self.phase = phase
        n, N = basis.n_control, basis.pieces
        umax, umin, L = robot.max_wheel_speed, robot.min_wheel_speed, robot.wheel_separation
        marg = cfg.wheel_margin_fraction * umax
        hi, lo = umax - marg, umin + 2.0 * marg
        vmin = cfg.min_speed_fraction * umax
        frac = np.arange(1, cfg.collocation + 1) / cfg.collocation
        bp = basis.breakpoints
        tc = np.concatenate([[0.0], *[bp[j] + frac * (bp[j + 1] - bp[j]) for j in range(N)]])
        M1, M2 = ca.DM(basis.design(tc, 1)), ca.DM(basis.design(tc, 2))
        X = ca.SX.sym("P", n, 2)
        p0, h, tgt, acc = (ca.SX.sym(s, 2) for s in ("p0", "h", "target", "acc"))
        vprev, wc = ca.SX.sym("vprev"), ca.SX.sym("wc")
        obs = world.obstacles
        n_obs = len(obs)
        # The radius kept by piece 0 from each obstacle: r, or less when the robot already
        # stands closer (integration, noise), like the feasible-set OCP's start relaxation.
        r0 = ca.SX.sym("r0", max(1, n_obs))
        H = ca.SX.sym("H", max(1, n_obs) * N, 3)  # rows (a_x, a_y, c) per obstacle and piece
        d1, d2 = ca.mtimes(M1, X), ca.mtimes(M2, X)
        v2 = d1[:, 0] ** 2 + d1[:, 1] ** 2
        cr = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        v3 = v2**1.5
        hv, lv = np.full(len(tc), hi), np.full(len(tc), lo)
        hv[0], lv[0] = umax, umin
        hi_c, lo_c = ca.DM(hv), ca.DM(lv)
        s3, s2 = 1.0 / umax**3, 1.0 / umax**2
        g: list[Any] = [
            (v3 + 0.5 * L * cr - hi_c * v2) * s3,
            (lo_c * v2 - v3 - 0.5 * L * cr) * s3,
            (v3 - 0.5 * L * cr - hi_c * v2) * s3,
            (lo_c * v2 - v3 + 0.5 * L * cr) * s3,
            (vmin**2 - v2) * s2,
        ]
        r = robot.radius
        for o, poly in enumerate(obs):
            for j in range(N):
                a, c = H[o * N + j, 0:2], H[o * N + j, 2]
                g.append(ca.sumsqr(a) - 1.0)  # |a| <= 1
                for v in poly.vertices:
                    g.append(a[0] * v[0] + a[1] * v[1] - c)  # obstacle on the far side
                rj = r0[o] if j == 0 else r
                for i in basis.support(j):
                    g.append(c + rj - (a[0] * X[i, 0] + a[1] * X[i, 1]))  # piece on this side
        # The field shrunk by the radius, for every control point but the first (the robot).
        w, hgt = world.width, world.height
        for k, top in ((0, w), (1, hgt)):
            g.append(r - X[1:, k])
            g.append(X[1:, k] - (top - r))
        self.n_ineq = int(sum(gi.shape[0] for gi in g))
        s10 = ca.mtimes(ca.DM(basis.design([0.0], 1)), X).T
        s20 = ca.mtimes(ca.DM(basis.design([0.0], 2)), X).T
        g.append(h[0] * s10[1] - h[1] * s10[0])
        g.append(h[0] * s10[0] + h[1] * s10[1])
        g.append(s20 - acc)  # acceleration continuity (bounds switch it on or off)
        G = ca.vertcat(*g)
        ST = ca.mtimes(ca.DM(basis.design([basis.horizon])), X).T
        f = ca.sumsqr(ST - tgt) / (umax * cfg.horizon) ** 2 + cfg.accel_weight * ca.sumsqr(
            d2
        ) / len(tc) * (cfg.horizon**2 / umax**2)
        acc_scale = umax / (cfg.horizon / N)
        v0 = h[0] * s10[0] + h[1] * s10[1]
        f = f + wc * ((v0 - vprev) ** 2 / umax**2 + ca.sumsqr(s20 - acc) / acc_scale**2)
        P = ca.vertcat(p0, h, tgt, acc, vprev, wc, r0)
        self.n, self.N, self.ng = n, N, int(G.shape[0])
        self.n_h = int(H.shape[0])
        self.n_p = int(P.shape[0])
        self.end_row = basis.design([basis.horizon])[0]
        x = ca.vertcat(ca.vec(X), ca.vec(H))
        self.nlp = {"x": x, "p": P, "f": f, "g": G}
        self.cfg = cfg
        self.vmin, self.umax = vmin, umax
        self.cold: Any = _build(self.nlp, "ipopt", cfg.max_iter, warm=False)
        self._warm: Any = None
        self.scale: FloatArray | None = None
        self.sqp: Any = None
        if solver == "sqpmethod":
            # As in the feasible-set OCP: the SQP works on the free control points (P0 is the
            # robot), preconditioned so that the cost Hessian in them is the identity (where
            # its quasi-Newton Hessian starts); the separating lines are not scaled.
            fg = ca.Function("fg", [x, P], [f, G])
            hess = ca.Function("hf", [ca.vec(X), P], [ca.hessian(f, ca.vec(X))[0]])
            free = [i for i in range(2 * n) if i not in (0, n)]
            hf = np.zeros((2 * n, 2 * n))
            for hx in ((1.0, 0.0), (0.0, 1.0)):
                pv = np.zeros(self.n_p)
                pv[2:4] = hx
                pv[9] = cfg.continuity_weight
                hf += 0.5 * np.asarray(hess(np.zeros(2 * n), pv))
            ev, V = np.linalg.eigh(hf[np.ix_(free, free)])
            ev = np.maximum(ev, 1e-4 * float(ev.max()))
            self.scale = (V / np.sqrt(ev)) @ V.T  # x_free = scale @ z
            self.unscale = (V * np.sqrt(ev)) @ V.T
            self.free = np.array(free)
            z = ca.SX.sym("z", len(free))
            zh = ca.SX.sym("zh", 3 * self.n_h)
            xf = ca.mtimes(ca.DM(self.scale), z)
            xfull = ca.vertcat(P[0], xf[: n - 1], P[1], xf[n - 1 :], zh)
            f2, g2 = fg(xfull, P)
            self.sqp = _build(
                {"x": ca.vertcat(z, zh), "p": P, "f": f2, "g": g2},
                "sqpmethod",
                cfg.sqp_max_iter,
                warm=True,
                # Its benchmark (dense QPs, slower than its IPOPT) was measured with qpOASES.
                qpsol="qpoases",
            )

    @property
    def warm(self) -> Any:
        """IPOPT with the warm-start options (built at first use)."""
        if self._warm is None:
            self._warm = _build(self.nlp, "ipopt", self.cfg.max_iter, warm=True)
        return self._warm


class MonolithicOCP:
    """The monolithic OCP for one world; one NLP per phase of the time grid, built lazily.

    ``solver`` is ``"ipopt"`` (the default) or ``"sqpmethod"`` (CasADi's SQP with qpOASES on a
    preconditioned problem, IPOPT as the fallback of every solve that does not end certified,
    as in the feasible-set OCP). With ``multipliers`` a warm solve also starts from the
    multipliers of the previous solve (IPOPT then with its warm-start options).

    Raises:
        PlanInputError: (constructor) an unusable configuration or solver name.
    """

    def __init__(
        self,
        world: World,
        config: OCPConfig | None = None,
        solver: str = "ipopt",
        multipliers: bool = False,
    ) -> None:
        if solver not in SOLVERS:
            raise PlanInputError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
        self.world = world
        self.config = config or OCPConfig()
        self.config.validate()
        self.solver_name = solver
        self.multipliers = multipliers
        self.basis = self.config.basis()
        self._structures: dict[int, _MonoStructure] = {}
        #: The last certified solve: (trajectory, separating lines (n_h x 3), duals by solver).
        self._last: tuple[SplineTrajectory, FloatArray] | None = None
        self._duals: dict[str, tuple[Any, Any]] = {}
        w, hgt = world.width, world.height
        self._field = ConvexPolygon.from_vertices([[0.0, 0.0], [w, 0.0], [w, hgt], [0.0, hgt]])
        self.n = self.basis.n_control
        self.N = self.basis.pieces
        st = self.structure(0.0)
        self.ng, self.n_h = st.ng, st.n_h

    def structure(self, phase: float = 0.0) -> _MonoStructure:
        """The built NLP of ``phase`` (s, rounded to 1 ms), built at first use and cached."""
        key = round(phase * 1000)
        if key not in self._structures:
            self._structures[key] = _MonoStructure(
                self.world, self.config, key / 1000, self.solver_name
            )
        return self._structures[key]

    @property
    def size(self) -> tuple[int, int]:
        """(decision variables, constraints) of the NLP."""
        return 2 * self.n + 3 * self.n_h, self.ng

    def warm_up(self, phases: Sequence[float] = (0.0,)) -> None:
        """Build the NLPs (and the warm IPOPT when used) of ``phases`` now."""
        for ph in phases:
            st = self.structure(ph)
            if self.multipliers and self.solver_name == "ipopt":
                _ = st.warm

    def reset(self) -> None:
        """Forget the previous solve (its lines and multipliers)."""
        self._last = None
        self._duals.clear()

    def _lines_from_guess(self, st: _MonoStructure, guess: FloatArray) -> FloatArray:
        """Separating lines from each obstacle's centroid towards each piece of the guess."""
        N = st.N
        H0 = np.zeros((st.n_h, 3))
        for o, poly in enumerate(self.world.obstacles):
            cen = poly.centroid
            for j in range(N):
                mid = guess[list(st.basis.support(j))].mean(axis=0)
                a = mid - cen
                a = a / max(float(np.hypot(*a)), 1e-9)
                H0[o * N + j] = [a[0], a[1], float(np.max(poly.vertices @ a))]
        return H0

    def _shifted_lines(self, st: _MonoStructure, start_time: float) -> FloatArray | None:
        """The previous solve's lines moved with their grid interval: new piece ``j`` takes the
        lines of the old piece holding its midpoint (the last one beyond the old horizon)."""
        if self._last is None:
            return None
        traj, Hold = self._last
        N = st.N
        old_bp = traj.start_time + traj.basis.breakpoints
        new_bp = start_time + st.basis.breakpoints
        mids = 0.5 * (new_bp[:-1] + new_bp[1:])
        old_j = np.clip(np.searchsorted(old_bp, mids, side="right") - 1, 0, traj.basis.pieces - 1)
        n_obs = len(self.world.obstacles)
        rows = (np.arange(max(1, n_obs))[:, None] * traj.basis.pieces + old_j[None, :]).ravel()
        if rows.max() >= Hold.shape[0] or traj.basis.pieces != N:
            return None
        out: FloatArray = Hold[rows].copy()
        return out

    def _check_lines(
        self, st: _MonoStructure, cp: FloatArray, H: FloatArray, r0: FloatArray
    ) -> str:
        """The separation proof of the solution: empty when, along the direction of each
        solved line, every control point of every piece lies at least the radius (``r0`` for
        piece 0) beyond the obstacle's furthest vertex -- by the convex-hull property the whole
        piece then keeps that distance. Exact for the solved directions, so the solver's
        tolerance on ``|a| <= 1`` and on the offsets does not matter."""
        tol = 1e-6
        r, N = self.world.robot.radius, st.N
        sup = np.array([list(st.basis.support(j)) for j in range(N)])
        pts = cp[sup]  # N x (d + 1) x 2
        need = np.full(N, r)
        for o, poly in enumerate(self.world.obstacles):
            a = H[o * N : (o + 1) * N, :2]
            norm = np.hypot(a[:, 0], a[:, 1])
            if not np.all(norm > 1e-9):
                return f"a separating line of obstacle {o} has no direction"
            u = a / norm[:, None]
            far = np.max(poly.vertices @ u.T, axis=0)  # the obstacle's extent along each line
            near = np.min(np.einsum("jkc,jc->jk", pts, u), axis=1)
            need[0] = r0[o]
            bad = np.nonzero(near - far < need - tol)[0]
            if bad.size:
                return f"piece {int(bad[0])} is not separated from obstacle {o} by the radius"
        return ""

    def solve_state(
        self,
        state: InitialState,
        target: ArrayLike,
        guess: FloatArray,
        start_time: float = 0.0,
        warm: bool = False,
        phase: float = 0.0,
    ) -> OCPResult:
        """Solve from ``state`` towards ``target`` (m) from the control points ``guess``
        (n x 2); the result is ``ok`` only when the solver converged and the certificate holds
        (start, wheel limits and speed on a dense grid, control points in the field, and the
        separation proof of every piece from every obstacle).

        With ``warm`` the separating lines start from the previous certified solve's, moved
        with the time grid, and (``multipliers``) so do the multipliers. Solver failure is
        reported in the result, never raised.

        Raises:
            PlanInputError: NaN in the state, target or guess, or a guess of the wrong shape.
        """
        state.validate()
        cfg = self.config
        st = self.structure(phase)
        tgt = np.asarray(target, dtype=np.float64)
        if tgt.shape != (2,) or not np.all(np.isfinite(tgt)):
            raise PlanInputError(f"target must be two finite numbers, got {target!r}")
        guess = np.asarray(guess, dtype=np.float64)
        if guess.shape != (st.n, 2) or not np.all(np.isfinite(guess)):
            raise PlanInputError(f"guess must be finite control points of shape ({st.n}, 2)")
        n = st.n
        p0 = np.array([state.x, state.y])
        h = np.array([math.cos(state.theta), math.sin(state.theta)])
        obs = self.world.obstacles
        r = self.world.robot.radius
        r0 = np.full(max(1, len(obs)), r)
        for o, poly in enumerate(obs):
            d0 = -poly.margin(p0)
            if r - _START_SLACK <= d0 < r:
                r0[o] = d0 - 1e-6
        acc = np.zeros(2) if state.accel is None else np.asarray(state.accel, dtype=np.float64)
        soft = cfg.continuity_weight > 0
        vprev = 0.0 if state.speed is None else float(np.clip(state.speed, st.vmin, st.umax))
        wc = cfg.continuity_weight if (soft and state.speed is not None) else 0.0
        p = np.concatenate([p0, h, tgt, acc, [vprev, wc], r0])
        lbg, ubg = np.full(st.ng, -np.inf), np.zeros(st.ng)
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
        H0 = self._shifted_lines(st, start_time) if warm else None
        if H0 is None:
            H0 = self._lines_from_guess(st, guess)
        xc = guess.T.ravel().copy()
        xc[0], xc[n] = p0
        x0 = np.concatenate([xc, H0.T.ravel()])
        nx = x0.size
        lbx, ubx = np.full(nx, -np.inf), np.full(nx, np.inf)
        lbx[0] = ubx[0] = p0[0]
        lbx[n] = ubx[n] = p0[1]
        args: dict[str, Any] = {"x0": x0, "p": p, "lbg": lbg, "ubg": ubg, "lbx": lbx, "ubx": ubx}
        use_duals = warm and self.multipliers
        if self.solver_name == "sqpmethod":
            assert st.scale is not None
            sargs: dict[str, Any] = {
                "x0": np.concatenate([st.unscale @ xc[st.free], H0.T.ravel()]),
                "p": p,
                "lbg": lbg,
                "ubg": ubg,
            }
            if use_duals and "sqp" in self._duals:
                sargs["lam_g0"] = self._duals["sqp"][1]
            res, xs, lam = self._run(st, st.sqp, sargs, state, start_time, r0, sqp=True)
            if res.ok:
                self._keep(res, xs, lam, "sqp")
                return res
            res2, xs2, lam2 = self._run(st, st.cold, args, state, start_time, r0, sqp=False)
            if res2.ok:
                self._keep(res2, xs2, lam2, "ipopt")
            return replace(
                res2,
                status=f"{res2.status} (IPOPT, after the SQP: {res.status})",
                iterations=res.iterations + res2.iterations,
                solve_ms=res.solve_ms + res2.solve_ms,
                cpu_ms=res.cpu_ms + res2.cpu_ms,
            )
        solver = st.cold
        if use_duals and "ipopt" in self._duals:
            solver = st.warm
            args["lam_x0"], args["lam_g0"] = self._duals["ipopt"]
        res, xs, lam = self._run(st, solver, args, state, start_time, r0, sqp=False)
        if res.ok:
            self._keep(res, xs, lam, "ipopt")
        return res

    def _keep(self, res: OCPResult, xs: FloatArray, lam: tuple[Any, Any], key: str) -> None:
        assert res.trajectory is not None
        n = res.trajectory.basis.n_control
        self._last = (res.trajectory, xs[2 * n :].reshape(3, -1).T.copy())
        self._duals[key] = lam

    def _run(
        self,
        st: _MonoStructure,
        solver: Any,
        args: dict[str, Any],
        state: InitialState,
        start_time: float,
        r0: FloatArray,
        sqp: bool,
    ) -> tuple[OCPResult, FloatArray, tuple[Any, Any]]:
        """One solver call and the certificate of its result (timed together)."""
        n, p = st.n, args["p"]
        t0, c0 = time.perf_counter(), time.process_time()
        with quiet():
            sol = solver(**args)
        try:
            stats = solver.stats()
        except RuntimeError:
            stats = {"return_status": "no status", "success": False}
        status = str(stats.get("return_status", "unknown"))
        iters = int(stats.get("iter_count", -1))
        xs = np.asarray(sol["x"], dtype=np.float64).ravel()
        if sqp:
            assert st.scale is not None
            full = np.empty(2 * n + 3 * st.n_h)
            full[[0, n]] = p[0:2]
            full[st.free] = st.scale @ xs[: 2 * n - 2]
            full[2 * n :] = xs[2 * n - 2 :]
            xs = full
        cp = xs[: 2 * n].reshape(2, n).T.copy()
        cost = float(np.sum((st.end_row @ cp - p[4:6]) ** 2))
        lam = (sol["lam_x"], sol["lam_g"])
        usable = bool(stats.get("success", False)) or status in _USABLE
        if not usable or not np.all(np.isfinite(xs)):
            ms, cpu = (time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3
            return OCPResult(False, status, iters, ms, cost, None, None, cp, cpu), xs, lam
        traj = SplineTrajectory(st.basis, cp, start_time)
        cert = certify(traj, [self._field] * st.N, self.world.robot, state=state, tol=1e-6)
        why = "" if not cert.ok else self._check_lines(st, cp, xs[2 * n :].reshape(3, -1).T, r0)
        ms, cpu = (time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3
        if not cert.ok or why:
            msg = f"certificate: {cert.reason if not cert.ok else why}"
            return OCPResult(False, msg, iters, ms, cost, None, cert, cp, cpu), xs, lam
        return OCPResult(True, status, iters, ms, cost, traj, cert, cp, cpu), xs, lam

    def solve(
        self, pose: Sequence[float], target: ArrayLike, guess: FloatArray
    ) -> MonolithicResult:
        """Solve cold from ``pose`` (x, y, theta) towards ``target``, from ``guess`` (n x 2).

        Raises:
            PlanInputError: a non-finite pose or target.
        """
        x0_, y0_, th = (float(v) for v in pose)
        tgt = np.asarray(target, dtype=np.float64)
        if not (all(map(math.isfinite, (x0_, y0_, th))) and np.all(np.isfinite(tgt))):
            raise PlanInputError("pose and target must be finite")
        res = self.solve_state(InitialState(x0_, y0_, th), tgt, guess)
        if res.control_points is None:
            clear = -math.inf
        else:
            traj = SplineTrajectory(self.basis, res.control_points)
            clear = obstacle_clearance(
                self.world, traj.local(np.linspace(0.0, self.basis.horizon, 400))
            )
        return MonolithicResult(
            res.ok, res.status, res.iterations, res.solve_ms, res.cpu_ms, res.trajectory, clear
        )


class _MonolithicAsOCP(FeasibleSetOCP):
    """The feasible-set OCP's interface solved by the monolithic OCP (the sets are ignored:
    the obstacles are constraints), so the receding-horizon loop runs it unchanged.

    The loop tries further variants of a step (another set assignment of the same guess, the
    same rollout from other start sets) that differ only in their sets: for the monolithic OCP
    they are the same problem, so a repeat of the last failed problem returns that failure
    again without solving (and without counting its time twice).
    """

    def __init__(self, mono: MonolithicOCP) -> None:
        super().__init__(mono.world.robot, mono.config)
        self.mono = mono
        self._failed: tuple[bytes, OCPResult] | None = None

    def warm_up(self) -> None:
        """Build the monolithic NLPs of every phase of the loop."""
        self.mono.warm_up(self.phases)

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
        """:meth:`MonolithicOCP.solve_state`; ``piece_sets`` and ``backend`` are ignored."""
        del piece_sets, backend
        key = repr((state, np.asarray(target).tolist(), start_time, warm, phase)).encode()
        key += np.asarray(guess, dtype=np.float64).tobytes()
        if self._failed is not None and self._failed[0] == key:
            return replace(self._failed[1], solve_ms=0.0, cpu_ms=0.0)
        res = self.mono.solve_state(state, target, guess, start_time, warm, phase)
        self._failed = None if res.ok else (key, res)
        return res


class MonolithicPlanner(RecedingHorizonPlanner):
    """The receding-horizon planner with the monolithic OCP in place of the feasible-set OCP:
    the same loop (targets from the global plan's waypoints and sets, guesses, continuity,
    retries, fallback and controlled stop), for a like-for-like closed-loop comparison; run
    it with :func:`~hierplan.trajectory.simulate.simulate` (``planner=``).

    Raises:
        PlanInputError: (constructor) an unusable configuration or solver name.
    """

    def __init__(
        self,
        world: World,
        config: RHCConfig | None = None,
        solver: str = "ipopt",
        multipliers: bool = False,
    ) -> None:
        super().__init__(world.robot, config)
        phases = self.ocp.phases
        self.monolithic = MonolithicOCP(world, self.config.ocp, solver, multipliers)
        self.ocp = _MonolithicAsOCP(self.monolithic)
        self.ocp.phases = phases
