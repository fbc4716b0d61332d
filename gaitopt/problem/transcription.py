"""Collocation schemes: how a continuous trajectory becomes finitely many points and equations.

Every scheme here is the same idea written with different numbers. The step [0, T] is cut into N
intervals, interval k of length h_k = T f_k (the *mesh* is the fractions f, summing to 1; uniform by
default); each interval carries ``len(tau)`` points at local times ``tau`` in [0, 1] (the first and
last are shared with the neighbours). The state x and its derivative ẋ at those points are tied by
linear *defect* equations

    A @ X = h_k * B @ Xdot        (one row per equation, one column per local point),

and integrals are ``Σ_k h_k * weights @ L``. So a scheme is only ``(tau, A, B, weights)``; the base
class turns them into constraints, quadrature and interpolation for any dynamics. The number of
intervals is structure (it sizes the NLP); the fractions are numbers, so a gait problem takes them as
parameters and an adaptive mesh moves its intervals without rebuilding anything. Trapezoidal and Hermite–Simpson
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

    def uniform(self) -> np.ndarray:
        """The uniform mesh: N equal fractions."""
        return np.full(self.intervals, 1.0 / self.intervals)

    def check_mesh(self, fractions) -> np.ndarray:
        """``fractions`` as a float array, checked: N positive numbers summing to 1."""
        f = self.uniform() if fractions is None else np.asarray(fractions, dtype=float).ravel()
        if f.shape != (self.intervals,) or not np.all(f > 0) or abs(f.sum() - 1.0) > 1e-9:
            raise ValueError(
                f"a mesh of {self.intervals} intervals is {self.intervals} positive fractions "
                f"summing to 1, got {np.round(f, 6).tolist()}"
            )
        return f

    def points(self, fractions=None):
        """Normalized times in [0, 1] of all points of the step on the mesh ``fractions``
        (uniform if None). Symbolic fractions (CasADi) give symbolic times."""
        if fractions is None or isinstance(fractions, np.ndarray | list | tuple):
            f = self.check_mesh(fractions)
            starts = np.concatenate([[0.0], np.cumsum(f)[:-1]])
            inner = (starts[:, None] + f[:, None] * self.tau[None, 1:]).ravel()
            return np.concatenate([[0.0], inner])
        starts = ca.vertcat(0, ca.cumsum(fractions)[:-1])
        inner = [starts[k] + fractions[k] * t for k in range(self.intervals) for t in self.tau[1:]]
        return ca.vertcat(0, *inner)

    def interval_slice(self, k: int) -> slice:
        """Indices of interval k's points in the global point list."""
        start = k * self.per_interval
        return slice(start, start + len(self.tau))

    def defects(self, X: ca.SX, Xdot: ca.SX, h) -> list[ca.SX]:
        """Defect residuals (each a column) for states ``X`` and derivatives ``Xdot`` (n_x × P);
        ``h`` is each interval's length (a scalar for a uniform mesh)."""
        A, B = ca.DM(self.A), ca.DM(self.B)
        out = []
        for k in range(self.intervals):
            s = self.interval_slice(k)
            h_k = h if _size(h) == 1 else h[k]
            residual = X[:, s] @ A.T - h_k * (Xdot[:, s] @ B.T)
            out.append(ca.vec(residual))
        return out

    def quadrature(self, fractions=None):
        """Weights w (P,) with ∫_0^T L dt ≈ T * w @ L over all points, on the mesh ``fractions``
        (numeric, or CasADi symbols for weights that follow a parametric mesh)."""
        numeric = fractions is None or isinstance(fractions, np.ndarray | list | tuple)
        f = self.check_mesh(fractions) if numeric else fractions
        w = [0.0] * self.n_points
        for k in range(self.intervals):
            for i, j in enumerate(range(*self.interval_slice(k).indices(self.n_points))):
                if self.weights[i] != 0.0:
                    w[j] = w[j] + self.weights[i] * f[k]
        return np.array(w, dtype=float) if numeric else w

    def local_control_nodes(self) -> np.ndarray:
        return np.arange(len(self.tau)) if self.control_nodes is None else self.control_nodes

    def interval_of(self, t: float, times: np.ndarray) -> int:
        """The interval holding time ``t``, for points at ``times`` (any mesh)."""
        starts = np.asarray(times)[:: self.per_interval][: self.intervals]
        return int(np.clip(np.searchsorted(starts, t, side="right") - 1, 0, self.intervals - 1))

    def mesh_of(self, times: np.ndarray) -> np.ndarray:
        """The mesh fractions of a trajectory stored at this scheme's ``times``."""
        breaks = np.asarray(times, dtype=float)[:: self.per_interval]
        return np.diff(breaks) / (breaks[-1] - breaks[0])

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
            idx = self.nodes_of(self.interval_of(ti, times), control)
            out[i] = lagrange(times[idx], values[idx], ti)
        return out

    def control_samples(self, samples: int) -> np.ndarray:
        """Weights (S, n_c) giving an interval's control polynomial at S local times strictly
        between its control nodes (and before the first, for LGR): where a polynomial through
        the nodes can overshoot a bound the nodes respect."""
        nodes = self.tau[self.local_control_nodes()]
        if len(nodes) <= 2:
            return np.zeros((0, len(nodes)))  # linear: within bounds whenever the nodes are
        grid = np.linspace(0.0, 1.0, samples + 1)
        local = np.array([s for s in grid if np.min(np.abs(nodes - s)) > 1e-9])
        eye = np.eye(len(nodes))
        return np.array([[lagrange(nodes, eye[j], s) for j in range(len(nodes))] for s in local])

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


def _size(value) -> int:
    """Number of entries of a float, a sequence, an array or a CasADi matrix."""
    return int(value.numel()) if hasattr(value, "numel") else int(np.size(value))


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
        self.A = derivative_matrix(self.tau, roots)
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


def derivative_matrix(nodes: Sequence[float], at: Sequence[float]) -> np.ndarray:
    """D (len(at) × len(nodes)): D @ values is the derivative, at ``at``, of the interpolating
    polynomial through (nodes, values)."""
    derivatives = [_basis(nodes, r).deriv() for r in range(len(nodes))]
    return np.array([[float(d(t)) for d in derivatives] for t in at])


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
