"""Clamped B-splines of the flat outputs (paper Sec. III.B.2), time in seconds, positions in metres.

A :class:`SplineBasis` fixes the *structure*: degree ``d``, number of polynomial pieces ``N``,
smoothness ``s`` (the curve is C^(s-1) at the interior breakpoints) and the horizon ``T``. The
knots are uniform on ``[0, T]``, the ends are clamped (multiplicity ``d + 1``) and every interior
breakpoint has multiplicity ``d + 1 - s``, which gives

    n = N (d + 1 - s) + s

control points. This is the paper's ``n = N (r - s) + s`` with the paper's ``r`` read as the
spline *order* ``d + 1`` (OPTRAGEN's convention). Piece ``j`` (the span between breakpoints ``j``
and ``j + 1``) depends on exactly ``d + 1`` consecutive control points, :meth:`SplineBasis.support`;
a piece lies in the convex hull of those points, which is what makes the feasible-set
constraints linear (paper Eqs. 2-3).

Design matrices (value and derivatives at given times) are built once per structure and reused:
``S^(k)(t_i) = M_k[i] @ P`` for control points ``P`` (n x 2).
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import BSpline

from hierplan.trajectory.errors import SplineError

__all__ = ["SplineBasis", "SplineTrajectory"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SplineBasis:
    """Structure of a clamped B-spline on ``[0, horizon]`` seconds.

    Raises:
        SplineError: (from ``__post_init__``) degree < 1, pieces < 1, smoothness outside
            ``[1, degree]`` or a non-positive/non-finite horizon.
    """

    degree: int = 3
    pieces: int = 8
    smoothness: int = 3
    horizon: float = 4.0
    #: Length (s) of the first piece; the others share the rest equally. ``None``: uniform.
    #: A shorter first piece keeps the piece boundaries of consecutive receding-horizon plans
    #: on one absolute time grid (see :mod:`hierplan.trajectory.rhc`).
    first_piece: float | None = None

    def __post_init__(self) -> None:
        if self.degree < 1:
            raise SplineError(f"degree must be >= 1, got {self.degree}")
        if self.pieces < 1:
            raise SplineError(f"pieces must be >= 1, got {self.pieces}")
        if not 1 <= self.smoothness <= self.degree:
            raise SplineError(
                f"smoothness must be in [1, degree={self.degree}], got {self.smoothness}"
            )
        if not (np.isfinite(self.horizon) and self.horizon > 0):
            raise SplineError(f"horizon must be a positive number of seconds, got {self.horizon}")
        if self.first_piece is not None and not (
            0.0 < self.first_piece <= self.horizon
            and (self.pieces > 1 or self.first_piece == self.horizon)
        ):
            raise SplineError(f"first_piece must be in (0, horizon], got {self.first_piece}")

    @property
    def n_control(self) -> int:
        """Number of control points, ``N (d + 1 - s) + s``."""
        return self.pieces * (self.degree + 1 - self.smoothness) + self.smoothness

    @cached_property
    def breakpoints(self) -> FloatArray:
        """The ``N + 1`` piece boundaries (s) on ``[0, T]``."""
        if self.first_piece is None or self.pieces == 1:
            return np.linspace(0.0, self.horizon, self.pieces + 1)
        rest = np.linspace(self.first_piece, self.horizon, self.pieces)
        return np.concatenate([[0.0], rest])

    @cached_property
    def knots(self) -> FloatArray:
        """Full clamped knot vector (s), length ``n + d + 1``."""
        d, bp = self.degree, self.breakpoints
        mult = d + 1 - self.smoothness
        inner = np.repeat(bp[1:-1], mult)
        return np.concatenate([np.full(d + 1, 0.0), inner, np.full(d + 1, self.horizon)])

    def support(self, piece: int) -> range:
        """Indices of the ``d + 1`` control points that define piece ``piece`` (0-based)."""
        if not 0 <= piece < self.pieces:
            raise SplineError(f"piece must be in [0, {self.pieces}), got {piece}")
        start = piece * (self.degree + 1 - self.smoothness)
        return range(start, start + self.degree + 1)

    def piece_of(self, t: float) -> int:
        """Index of the piece that contains time ``t`` (clipped to ``[0, T]``)."""
        j = int(np.searchsorted(self.breakpoints, np.clip(t, 0.0, self.horizon), side="right")) - 1
        return min(max(j, 0), self.pieces - 1)

    def design(self, times: ArrayLike, derivative: int = 0) -> FloatArray:
        """Matrix ``M`` (len(times) x n) with ``S^(derivative)(times) = M @ P``.

        Times outside ``[0, T]`` are clipped: the curve is only defined on its horizon.
        """
        t = np.clip(np.atleast_1d(np.asarray(times, dtype=np.float64)), 0.0, self.horizon)
        n = self.n_control
        spl = BSpline(self.knots, np.eye(n), self.degree, extrapolate=False)
        m = spl.derivative(derivative)(t) if derivative else spl(t)
        # BSpline leaves the right end point of a clamped spline at NaN with extrapolate=False;
        # evaluate it as the left limit there.
        bad = ~np.isfinite(m).all(axis=1)
        if bad.any():
            spl_e = BSpline(self.knots, np.eye(n), self.degree, extrapolate=True)
            f = spl_e.derivative(derivative) if derivative else spl_e
            m[bad] = f(t[bad])
        return np.asarray(m, dtype=np.float64)

    def dense_grid(self, samples_per_piece: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Design matrices of a dense check grid, built once per structure and cached.

        Returns ``(M_pieces, M1, M2)``: ``M_pieces`` stacks ``samples_per_piece`` evenly spaced
        times of every piece in order (piece ``j`` is rows ``j*k .. (j+1)*k - 1``), ``M1`` and
        ``M2`` are the first and second derivatives on ``pieces * k + 1`` evenly spaced times
        over the horizon.
        """
        return _dense_grid(self, samples_per_piece)

    def fit(self, times: ArrayLike, points: ArrayLike) -> FloatArray:
        """Least-squares control points (n x 2) of the curve through ``points`` at ``times``."""
        t = np.ascontiguousarray(times, dtype=np.float64).ravel()
        pinv = _fit_matrix(self, t.tobytes())
        return np.asarray(pinv @ np.asarray(points, dtype=np.float64), dtype=np.float64)


@functools.lru_cache(maxsize=256)
def _dense_grid(basis: SplineBasis, k: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    bp = basis.breakpoints
    tp = np.concatenate([np.linspace(bp[j], bp[j + 1], k) for j in range(basis.pieces)])
    t = np.linspace(0.0, basis.horizon, basis.pieces * k + 1)
    out = (basis.design(tp), basis.design(t, 1), basis.design(t, 2))
    for m in out:
        m.setflags(write=False)
    return out


@functools.lru_cache(maxsize=256)
def _fit_matrix(basis: SplineBasis, times: bytes) -> FloatArray:
    """The least-squares fit's pseudo-inverse for ``times`` (float64 bytes): receding-horizon
    guesses re-fit on the same few grids every step."""
    out = np.asarray(np.linalg.pinv(basis.design(np.frombuffer(times, dtype=np.float64))))
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=256)
def _taylor_matrix(basis: SplineBasis) -> FloatArray:
    """``(pieces, degree + 1, n)``: row ``[j, k]`` maps control points to ``S^(k)(b_j+) / k!``,
    the Taylor coefficients of piece ``j`` at its start ``b_j``."""
    d, bp = basis.degree, basis.breakpoints
    # Interpolate each piece's polynomial at d + 1 Chebyshev points inside it (values only:
    # derivatives of a spline with repeated interior knots are not all defined at the knots).
    u = 0.5 - 0.5 * np.cos((2.0 * np.arange(d + 1) + 1.0) * np.pi / (2.0 * d + 2.0))
    out = np.empty((basis.pieces, d + 1, basis.n_control))
    for j in range(basis.pieces):
        s = u * (bp[j + 1] - bp[j])
        vander = np.vander(s, d + 1, increasing=True)
        out[j] = np.linalg.solve(vander, basis.design(bp[j] + s))
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class SplineTrajectory:
    """A planar trajectory: ``basis`` and control points (n x 2, metres), starting at
    ``start_time`` (s, on the caller's clock). Evaluate with local or absolute time."""

    basis: SplineBasis
    control_points: FloatArray
    start_time: float = 0.0
    _splines: dict[int, BSpline] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )
    _taylor: list[tuple[float, tuple[tuple[float, float], ...]]] = field(
        default_factory=list, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        cp = np.asarray(self.control_points, dtype=np.float64)
        if cp.shape != (self.basis.n_control, 2):
            raise SplineError(f"control_points must be ({self.basis.n_control}, 2), got {cp.shape}")
        if not np.all(np.isfinite(cp)):
            raise SplineError("a control point is NaN or infinite")
        object.__setattr__(self, "control_points", cp)

    @property
    def end_time(self) -> float:
        """Absolute time (s) at which the horizon ends."""
        return self.start_time + self.basis.horizon

    def _spline(self, derivative: int) -> BSpline:
        if derivative not in self._splines:
            base = BSpline(self.basis.knots, self.control_points, self.basis.degree)
            self._splines[derivative] = base.derivative(derivative) if derivative else base
        return self._splines[derivative]

    def _pieces(self) -> list[tuple[float, tuple[tuple[float, float], ...]]]:
        """Per piece: its start (s) and the Taylor coefficients ``S^(k)(start+) / k!`` (x, y)
        for ``k = 0..degree``, evaluated once from the right of each breakpoint."""
        if not self._taylor:
            bp = self.basis.breakpoints[:-1]
            coef = _taylor_matrix(self.basis) @ self.control_points  # (pieces, degree + 1, 2)
            self._taylor.extend(
                (float(b), tuple((float(c[0]), float(c[1])) for c in coef[j]))
                for j, b in enumerate(bp)
            )
        return self._taylor

    def _scalar(self, tau: float, derivative: int) -> FloatArray:
        """``S^(derivative)(tau)`` for one local time by Horner's rule on the piece's
        polynomial: the follower evaluates the curve at 50 Hz, where a spline call's overhead
        dominates."""
        pieces = self._pieces()
        tau = min(max(tau, 0.0), self.basis.horizon)
        j = bisect.bisect_right(self.basis.breakpoints, tau) - 1
        j = min(max(j, 0), len(pieces) - 1)
        start, coef = pieces[j]
        s = tau - start
        x = y = 0.0
        for k in range(len(coef) - 1, derivative - 1, -1):
            f = math.perm(k, derivative)
            x = x * s + f * coef[k][0]
            y = y * s + f * coef[k][1]
        return np.array([x, y])

    def local(self, tau: ArrayLike, derivative: int = 0) -> FloatArray:
        """``S^(derivative)`` at local times ``tau`` (s since start), clipped to ``[0, T]``.

        Returns an array (len(tau) x 2) for array input, (2,) for a scalar.
        """
        t = np.asarray(tau, dtype=np.float64)
        if t.ndim == 0 and 0 <= derivative <= self.basis.degree:
            return self._scalar(float(t), derivative)
        out = self._spline(derivative)(np.clip(t, 0.0, self.basis.horizon))
        return np.asarray(out, dtype=np.float64)

    def at(self, t: ArrayLike, derivative: int = 0) -> FloatArray:
        """``S^(derivative)`` at absolute times ``t`` (s)."""
        return self.local(np.asarray(t, dtype=np.float64) - self.start_time, derivative)
