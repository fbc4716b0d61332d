"""Hand-made compass gaits whose every quantity is known in closed form (no solver involved).

The stance foot (foot_a) is pinned at the origin, so the hip is foot_a + r(sin θa, cos θa) and the
swing foot is hip - r(sin θb, cos θb) (r = 1, m = 5 per leg, the compass's defaults). A gait is
given either by its two leg angles or by the swing foot's path (the angles then follow by inverse
kinematics), each as a function of the step's phase s = t / T in [0, 1]. Velocities and
accelerations are central differences of those closed forms (error ~1e-10), not of the samples.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from gaitopt.results.gait import Gait, GaitSpec

R = 1.0  # leg length (m)
M_LEG = 5.0  # point mass at each mid-leg (kg)
G = 9.81
COORDINATES = ["base_x", "base_z", "hip_a", "hip_b"]

Phase = Callable[[np.ndarray], np.ndarray]


def half_angle(step_length: float) -> float:
    """The inter-leg half angle α whose symmetric stance spans ``step_length``: L = 2 r sin α."""
    return float(np.arcsin(step_length / (2 * R)))


def pinned_q(theta_a: np.ndarray, theta_b: np.ndarray) -> np.ndarray:
    """q = [hip_x, hip_z, θa, θb] with the stance foot at the origin."""
    return np.column_stack([R * np.sin(theta_a), R * np.cos(theta_a), theta_a, theta_b])


def pinned_v(theta_a: float, rate_a: float, rate_b: float) -> np.ndarray:
    """The velocity of the pinned compass with leg rates (θ̇a, θ̇b)."""
    return np.array([R * np.cos(theta_a) * rate_a, -R * np.sin(theta_a) * rate_a, rate_a, rate_b])


def angles_from_foot(x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Leg angles putting the swing foot at (x, z): the hip is the upper point at distance r from
    both feet."""
    d = np.hypot(x, z)
    normal = np.column_stack([z, -x]) / d[:, None]
    normal *= np.where(normal[:, 1] < 0, -1.0, 1.0)[:, None]  # the intersection above
    hip = np.column_stack([x, z]) / 2 + normal * np.sqrt(R**2 - d**2 / 4)[:, None]
    theta_a = np.arctan2(hip[:, 0], hip[:, 1])
    theta_b = np.arctan2(hip[:, 0] - x, hip[:, 1] - z)
    return theta_a, theta_b


def default_theta_a(step_length: float) -> Phase:
    """The stance leg rotates at a constant rate from -α to α."""
    alpha = half_angle(step_length)
    return lambda s: alpha * (2 * s - 1)


def default_theta_b(step_length: float) -> Phase:
    """The swing leg swings monotonically from α to -α; cos(πs) >= 1 - 2s keeps its foot at z >= 0
    (touching the ground only mid-step, where the feet pass), so it never reverses or overshoots."""
    alpha = half_angle(step_length)
    return lambda s: alpha * np.cos(np.pi * s)


def compass_gait(
    theta_a: Phase | None = None,
    theta_b: Phase | None = None,
    *,
    step_length: float = 0.5,
    step_time: float = 0.6,
    points: int = 61,
    u: Phase | None = None,
    lam: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
    v_plus: np.ndarray | None = None,
    objective: float = 1.0,
    success: bool = True,
    **spec: object,
) -> Gait:
    """A compass gait from leg-angle functions of the phase (defaults: a smooth symmetric step).

    ``objective`` is the solver's cost value; other keywords (``cost={"work": 1}``, ``intervals``,
    ...) go to the :class:`GaitSpec`."""
    theta_a = theta_a or default_theta_a(step_length)
    theta_b = theta_b or default_theta_b(step_length)
    return _gait(
        lambda s: pinned_q(theta_a(s), theta_b(s)),
        step_length,
        step_time,
        points,
        u,
        lam,
        v_plus,
        objective,
        success,
        spec,
    )


def foot_path_gait(x: Phase, z: Phase, **kwargs: object) -> Gait:
    """A compass gait whose swing foot follows (x(s), z(s)); keywords as :func:`compass_gait`."""

    def angles(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return angles_from_foot(np.atleast_1d(x(s)), np.atleast_1d(z(s)))

    return compass_gait(lambda s: angles(s)[0], lambda s: angles(s)[1], **kwargs)


def _gait(q_of_s, step_length, step_time, points, u, lam, v_plus, objective, success, spec) -> Gait:
    s = np.linspace(0.0, 1.0, points)
    h = 1e-5
    q = q_of_s(s)
    v = (q_of_s(s + h) - q_of_s(s - h)) / (2 * h * step_time)
    a = (q_of_s(s + h) - 2 * q + q_of_s(s - h)) / (h * h * step_time**2)
    torque = np.ones_like(s) if u is None else u(s)
    fx, fz = lam(s) if lam is not None else (10 * np.sin(2 * np.pi * s), 98.1 + 0 * s)
    return Gait(
        spec=GaitSpec(robot="compass", step_length=step_length, **spec),
        times=s * step_time,
        q=q,
        v=v,
        a=a,
        u=np.asarray(torque, dtype=float).reshape(points, 1),
        lam=np.column_stack([fx, fz]),
        v_plus=0.6 * v[-1] if v_plus is None else np.asarray(v_plus, dtype=float),
        impulse=np.array([1.5, 12.0]),
        success=success,
        status="Solve_Succeeded" if success else "Infeasible_Problem_Detected",
        cost=objective,
        iterations=17,
        solve_seconds=0.25,
        coordinate_names=list(COORDINATES),
        verification={"max_state_error": 1e-7, "periodicity_error": 1e-9, "impact_valid": True},
        solver_stats={"return_status": "Solve_Succeeded"},
    )
