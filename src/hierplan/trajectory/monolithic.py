"""The baseline the paper argues against: one OCP with every obstacle as nonlinear constraints.

Same spline, cost, initial conditions and wheel constraints as
:class:`~hierplan.trajectory.ocp.FeasibleSetOCP`, but no feasible sets. Instead, for every
obstacle ``o`` and every piece ``j`` a separating line ``a_oj . p = c_oj`` (three more decision
variables) with ``|a_oj| <= 1``, every obstacle vertex on one side (``a . v <= c``) and every
control point of the piece at least the robot radius on the other (``a . P_i >= c + r``). By the
convex-hull property the whole piece then keeps the robot radius from the obstacle, so this is
exactly as safe as the feasible-set formulation -- with ``3 N n_obs`` extra variables and
``N n_obs (d + 2 + vertices)`` extra bilinear constraints. The field boundary (shrunk by the
radius) bounds the control points.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hierplan.geometry import ConvexPolygon
from hierplan.trajectory.bspline import SplineTrajectory
from hierplan.trajectory.certificate import certify
from hierplan.trajectory.errors import PlanInputError
from hierplan.trajectory.ocp import OCPConfig, _build, quiet
from hierplan.world import World

__all__ = ["MonolithicOCP", "MonolithicResult"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MonolithicResult:
    """Outcome of one monolithic solve; ``ok`` requires convergence and the dense check
    (wheel limits, and every dense sample at least the robot radius from every obstacle)."""

    ok: bool
    status: str
    iterations: int
    solve_ms: float
    cpu_ms: float
    trajectory: SplineTrajectory | None
    min_clearance: float


class MonolithicOCP:
    """The monolithic OCP for one world; the NLP is built once (IPOPT).

    Raises:
        PlanInputError: (constructor) an unusable configuration.
    """

    def __init__(self, world: World, config: OCPConfig | None = None) -> None:
        self.world = world
        self.config = config or OCPConfig()
        self.config.validate()
        cfg, robot = self.config, world.robot
        basis = self.basis = cfg.basis()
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
        p0, h, tgt = (ca.SX.sym(s, 2) for s in ("p0", "h", "target"))
        obs = world.obstacles
        H = ca.SX.sym("H", max(1, len(obs)) * N, 3)  # rows (a_x, a_y, c) per obstacle and piece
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
                for i in basis.support(j):
                    g.append(c + r - (a[0] * X[i, 0] + a[1] * X[i, 1]))  # piece on this side
        self.n_ineq = int(sum(gi.shape[0] for gi in g))
        s10 = ca.mtimes(ca.DM(basis.design([0.0], 1)), X).T
        g.append(h[0] * s10[1] - h[1] * s10[0])
        g.append(h[0] * s10[0] + h[1] * s10[1])
        G = ca.vertcat(*g)
        ST = ca.mtimes(ca.DM(basis.design([basis.horizon])), X).T
        f = ca.sumsqr(ST - tgt) / (umax * cfg.horizon) ** 2 + cfg.accel_weight * ca.sumsqr(
            d2
        ) / len(tc) * (cfg.horizon**2 / umax**2)
        P = ca.vertcat(p0, h, tgt)
        self.n, self.N, self.ng = n, N, int(G.shape[0])
        self.n_h = int(H.shape[0])
        x = ca.vertcat(ca.vec(X), ca.vec(H))
        self.solver = _build({"x": x, "p": P, "f": f, "g": G}, "ipopt", cfg.max_iter, warm=False)
        self.vmin, self.umax = vmin, umax

    @property
    def size(self) -> tuple[int, int]:
        """(decision variables, constraints) of the NLP."""
        return 2 * self.n + 3 * self.n_h, self.ng

    def solve(
        self, pose: Sequence[float], target: ArrayLike, guess: FloatArray
    ) -> MonolithicResult:
        """Solve from ``pose`` (x, y, theta) towards ``target``, cold from ``guess`` (n x 2).

        Raises:
            PlanInputError: a non-finite pose or target.
        """
        x0_, y0_, th = (float(v) for v in pose)
        tgt = np.asarray(target, dtype=np.float64)
        if not (all(map(math.isfinite, (x0_, y0_, th))) and np.all(np.isfinite(tgt))):
            raise PlanInputError("pose and target must be finite")
        world, n, N = self.world, self.n, self.N
        h = np.array([math.cos(th), math.sin(th)])
        p = np.concatenate([[x0_, y0_], h, tgt])
        # Initial separating lines: from each obstacle's centroid towards the piece's guess.
        H0 = np.zeros((self.n_h, 3))
        for o, poly in enumerate(world.obstacles):
            cen = poly.centroid
            for j in range(N):
                mid = guess[list(self.basis.support(j))].mean(axis=0)
                a = mid - cen
                a = a / max(float(np.hypot(*a)), 1e-9)
                H0[o * N + j] = [a[0], a[1], float(np.max(poly.vertices @ a))]
        x0 = np.concatenate([guess.T.ravel(), H0.T.ravel()])
        x0[0], x0[n] = x0_, y0_
        nx = x0.size
        lbx, ubx = np.full(nx, -np.inf), np.full(nx, np.inf)
        r = world.robot.radius
        lbx[:n], ubx[:n] = r, world.width - r
        lbx[n : 2 * n], ubx[n : 2 * n] = r, world.height - r
        lbx[0] = ubx[0] = x0_
        lbx[n] = ubx[n] = y0_
        lbg, ubg = np.full(self.ng, -np.inf), np.zeros(self.ng)
        i0 = self.n_ineq
        lbg[i0] = ubg[i0] = 0.0
        lbg[i0 + 1], ubg[i0 + 1] = self.vmin, self.umax
        t0, c0 = time.perf_counter(), time.process_time()
        with quiet():
            sol = self.solver(x0=x0, p=p, lbg=lbg, ubg=ubg, lbx=lbx, ubx=ubx)
        ms, cpu = (time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3
        stats = self.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        iters = int(stats.get("iter_count", -1))
        xs = np.asarray(sol["x"], dtype=np.float64).ravel()
        cp = xs[: 2 * n].reshape(2, n).T.copy()
        usable = bool(stats.get("success", False)) or status == "Solved_To_Acceptable_Level"
        if not usable or not np.all(np.isfinite(cp)):
            return MonolithicResult(False, status, iters, ms, cpu, None, -math.inf)
        traj = SplineTrajectory(self.basis, cp)
        # Wheel limits via the same certificate, with the whole field as the only "set".
        w, hgt = world.width, world.height
        field = ConvexPolygon.from_vertices([[0.0, 0.0], [w, 0.0], [w, hgt], [0.0, hgt]])
        cert = certify(traj, [field] * N, world.robot)
        xy = traj.local(np.linspace(0.0, self.basis.horizon, 400))
        clear = min(
            (min(-poly.margin(q) for poly in world.obstacles) for q in xy), default=math.inf
        )
        ok = cert.ok and clear >= r - 1e-6
        return MonolithicResult(ok, status if cert.ok else cert.reason, iters, ms, cpu, traj, clear)
