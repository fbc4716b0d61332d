"""Collocation schemes: how a continuous trajectory becomes finitely many points and equations.

Every scheme here is the same idea written with different numbers. The step [0, T] is cut into N equal
intervals of length h = T/N; each interval carries ``len(tau)`` points at local times ``tau`` in [0, 1]
(the first and last are shared with the neighbours). The state x and its derivative ẋ at those points
are tied by linear *defect* equations

    A @ X = h * B @ Xdot        (one row per equation, one column per local point),

and integrals are ``h * weights @ L``. So a scheme is only ``(tau, A, B, weights)``; the base class turns
them into constraints, quadrature and interpolation for any dynamics. Trapezoidal and Hermite–Simpson
are the classic low-order rules; Legendre–Gauss–Radau (LGR) orthogonal collocation is what the study
used (GPOPS-II).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import casadi as ca
import numpy as np


class Transcription:
    """A collocation scheme on ``intervals`` equal intervals (subclasses set the local numbers)."""

    name: str = ""
    tau: np.ndarray  # (n,) local point times in [0, 1], tau[0] = 0, tau[-1] = 1
    A: np.ndarray  # (m, n) defect coefficients on values
    B: np.ndarray  # (m, n) defect coefficients on derivatives
    weights: np.ndarray  # (n,) quadrature weights on [0, 1]
    #: Local points whose controls define the interval's control polynomial. All of them for
    #: trapezoidal and Hermite–Simpson; only the collocation points for LGR, whose interval start is
    #: not a collocation point (controls may jump between intervals there).
    control_nodes: np.ndarray | None = None

    def __init__(self, intervals: int) -> None:
        if int(intervals) < 1:
            raise ValueError(f"intervals must be a positive integer, got {intervals!r}")
        self.intervals = int(intervals)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(intervals={self.intervals})"

    @property
    def per_interval(self) -> int:
        """Points each interval adds (its first point belongs to the previous interval)."""
        return len(self.tau) - 1

    @property
    def n_points(self) -> int:
        return self.intervals * self.per_interval + 1

    def points(self) -> np.ndarray:
        """Normalized times in [0, 1] of all points of the step."""
        k = np.arange(self.intervals)[:, None]
        inner = ((k + self.tau[None, 1:]) / self.intervals).ravel()
        return np.concatenate([[0.0], inner])

    def interval_slice(self, k: int) -> slice:
        """Indices of interval k's points in the global point list."""
        start = k * self.per_interval
        return slice(start, start + len(self.tau))

    def defects(self, X: ca.SX, Xdot: ca.SX, h: ca.SX) -> list[ca.SX]:
        """Defect residuals (each a column) for states ``X`` and derivatives ``Xdot`` (n_x × P)."""
        A, B = ca.DM(self.A), ca.DM(self.B)
        out = []
        for k in range(self.intervals):
            s = self.interval_slice(k)
            residual = X[:, s] @ A.T - h * (Xdot[:, s] @ B.T)
            out.append(ca.vec(residual))
        return out

    def quadrature(self) -> np.ndarray:
        """Weights w (P,) with ∫_0^T L dt ≈ T * w @ L over all points."""
        w = np.zeros(self.n_points)
        for k in range(self.intervals):
            w[self.interval_slice(k)] += self.weights / self.intervals
        return w

    def local_control_nodes(self) -> np.ndarray:
        return np.arange(len(self.tau)) if self.control_nodes is None else self.control_nodes

    def interval_of(self, t: float, step_time: float) -> int:
        return int(np.clip(int(t / step_time * self.intervals), 0, self.intervals - 1))

    def interpolate(
        self, t: np.ndarray | float, times: np.ndarray, values: np.ndarray, control: bool = False
    ) -> np.ndarray:
        """Values between points by the scheme's own polynomial on each interval.

        ``times`` (P,) and ``values`` (P, ...) as stored in a gait; returns values at ``t``.
        Why Lagrange on the interval's points: it is the polynomial the scheme assumes (linear for
        trapezoidal controls, quadratic for Hermite–Simpson, degree d for LGR). With
        ``control=True`` only the interval's control nodes are used.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((t.size, *values.shape[1:]))
        for i, ti in enumerate(t):
            idx = self.nodes_of(self.interval_of(ti, times[-1]), control)
            out[i] = lagrange(times[idx], values[idx], ti)
        return out

    def nodes_of(self, k: int, control: bool = False) -> np.ndarray:
        """Global indices of interval k's points (or of its control nodes)."""
        local = self.local_control_nodes() if control else np.arange(len(self.tau))
        return k * self.per_interval + local

    def start_control_weights(self) -> np.ndarray | None:
        """If the first point is not a control node: the weights extrapolating interval 0's control
        polynomial to t = 0 (so the first point's control, forces and path constraints are the
        motion's own); None otherwise."""
        nodes = self.local_control_nodes()
        if nodes[0] == 0:
            return None
        tau = self.tau[nodes]
        return np.array([lagrange(tau, np.eye(len(tau))[j], 0.0) for j in range(len(tau))])


def lagrange(nodes: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    """The Lagrange interpolant through (nodes, values) evaluated at t."""
    basis = np.ones(len(nodes))
    for j, xj in enumerate(nodes):
        for m, xm in enumerate(nodes):
            if m != j:
                basis[j] *= (t - xm) / (xj - xm)
    return np.tensordot(basis, values, axes=1)


class Trapezoidal(Transcription):
    """x_{k+1} − x_k = h/2 (ẋ_k + ẋ_{k+1}): second order, the simplest honest scheme."""

    name = "trapezoidal"
    tau = np.array([0.0, 1.0])
    A = np.array([[-1.0, 1.0]])
    B = np.array([[0.5, 0.5]])
    weights = np.array([0.5, 0.5])


class HermiteSimpson(Transcription):
    """Separated Hermite–Simpson: a cubic state per interval, fourth order, a midpoint each interval."""

    name = "hermite-simpson"
    tau = np.array([0.0, 0.5, 1.0])
    A = np.array(
        [
            [-1.0, 0.0, 1.0],  # Simpson: x1 − x0 = h/6 (ẋ0 + 4 ẋm + ẋ1)
            [-0.5, 1.0, -0.5],  # Hermite midpoint: xm = (x0+x1)/2 + h/8 (ẋ0 − ẋ1)
        ]
    )
    B = np.array([[1 / 6, 4 / 6, 1 / 6], [1 / 8, 0.0, -1 / 8]])
    weights = np.array([1 / 6, 4 / 6, 1 / 6])


class Radau(Transcription):
    """Legendre–Gauss–Radau orthogonal collocation of degree d (order 2d−1 at the interval ends)."""

    name = "lgr"

    def __init__(self, intervals: int, degree: int = 4) -> None:
        super().__init__(intervals)
        if int(degree) < 1:
            raise ValueError(f"LGR degree must be a positive integer, got {degree!r}")
        self.degree = int(degree)
        roots = np.array(ca.collocation_points(self.degree, "radau"))
        self.tau = np.concatenate([[0.0], roots])
        # Derivative of the interpolating polynomial through all d+1 points, at the d roots.
        derivatives = [_basis(self.tau, r).deriv() for r in range(len(self.tau))]
        self.A = np.array([[float(d(t)) for d in derivatives] for t in roots])
        self.B = np.hstack([np.zeros((self.degree, 1)), np.eye(self.degree)])
        self.control_nodes = np.arange(1, self.degree + 1)
        # Radau quadrature: integrate the polynomial through the d roots (exact to degree 2d−2).
        self.weights = np.concatenate([[0.0], _integrals(roots)])

    def __repr__(self) -> str:
        return f"Radau(intervals={self.intervals}, degree={self.degree})"


def _basis(nodes: Sequence[float], j: int) -> np.poly1d:
    """The j-th Lagrange basis polynomial on ``nodes`` (1 at node j, 0 at the others)."""
    poly = np.poly1d([1.0])
    for m, xm in enumerate(nodes):
        if m != j:
            poly *= np.poly1d([1.0, -xm]) / (nodes[j] - xm)
    return poly


def _integrals(nodes: np.ndarray) -> np.ndarray:
    """∫_0^1 of each Lagrange basis polynomial on ``nodes``."""
    antiderivatives = [_basis(nodes, j).integ() for j in range(len(nodes))]
    return np.array([F(1.0) - F(0.0) for F in antiderivatives])


SCHEMES = {"trapezoidal": Trapezoidal, "hermite-simpson": HermiteSimpson, "lgr": Radau}


@functools.lru_cache(maxsize=64)
def make_transcription(scheme: str, intervals: int, degree: int = 4) -> Transcription:
    """A scheme by name: ``"lgr"`` (with ``degree``), ``"hermite-simpson"`` or ``"trapezoidal"``.

    Cached: a transcription is immutable once made, and verifying or resampling a library's
    gaits asks for the same few again and again."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}; choose one of {', '.join(SCHEMES)}")
    if scheme == "lgr":
        return Radau(intervals, degree)
    return SCHEMES[scheme](intervals)
