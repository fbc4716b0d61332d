"""Verification of a gait, independent of the transcription that produced it.

Why: a collocation solution satisfies its *discrete* equations; whether it is a motion of the real
continuous system is a separate fact. We check it with numeric Pinocchio (not the CasADi functions the
optimizer used) and an adaptive integrator at tight tolerances:

- each interval is forward-simulated from its own starting point with the optimized input (the
  scheme's interpolant) and compared with the optimized state at the interval's end. Integrating the
  whole step from t = 0 instead would say little: the stance leg is an inverted pendulum, so an
  open-loop run of a slow step diverges whatever the accuracy of the solution;
- the simulated pre-impact state goes through the impact map and the relabelling and is compared
  with the initial state (periodicity error);
- contact forces, friction, bounds and clearance are checked between the points too;
- the impact is checked for validity: the impulse pushes (Λ_N ≥ 0) and the trailing foot lifts off.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from gaitopt.transcription import make_transcription

TOLERANCE = 1e-7  # what counts as a violation, in the constraint's own units


class ContactModel:
    """Numeric constrained dynamics of a robot standing on one foot (numeric Pinocchio only)."""

    def __init__(self, robot) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.axes = list(robot.contact_axes)
        self.B = robot.actuation
        nv, nc = self.model.nv, len(self.axes)
        self._kkt = np.zeros((nv + nc, nv + nc))  # re-used: this runs in the integrator's loop
        self._rhs = np.zeros(nv + nc)
        self._zero = np.zeros(nv)
        self._lower = np.tril_indices(nv, -1)
        self._ids: dict[str, int] = {}

    def frame_id(self, name: str) -> int:
        if name not in self._ids:
            self._ids[name] = self.model.getFrameId(name)
        return self._ids[name]

    def jacobian(self, q: np.ndarray, frame: str) -> np.ndarray:
        J = pin.computeFrameJacobian(
            self.model, self.data, q, self.frame_id(frame), pin.LOCAL_WORLD_ALIGNED
        )
        return J[self.axes, :]

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    def _solve_kkt(self, q, frame: str, top: np.ndarray, bottom: np.ndarray) -> np.ndarray:
        """Solve [M −Jᵀ; J 0] [x; y] = [top; bottom] (M from crba, J of ``frame``)."""
        nv, K = self.model.nv, self._kkt
        K[:nv, :nv] = pin.crba(self.model, self.data, q)  # upper triangle only
        K[self._lower] = K[self._lower[1], self._lower[0]]
        J = self.jacobian(q, frame)
        K[nv:, :nv] = J
        K[:nv, nv:] = -J.T
        self._rhs[:nv], self._rhs[nv:] = top, bottom
        return np.linalg.solve(K, self._rhs)

    def forward(self, q, v, u, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """Acceleration and contact force with ``frame`` held still: the KKT system."""
        model, data = self.model, self.data
        b = pin.nonLinearEffects(model, data, q, v)
        pin.forwardKinematics(model, data, q, v, self._zero)
        drift = pin.getFrameClassicalAcceleration(
            model, data, self.frame_id(frame), pin.LOCAL_WORLD_ALIGNED
        ).linear[self.axes]
        sol = self._solve_kkt(q, frame, self.B @ u - b, -drift)
        return sol[: model.nv], sol[model.nv :]

    def impact(self, q, v_minus, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """Plastic impact at ``frame``: post-impact velocity and impulse."""
        M = self.mass_matrix(q)
        sol = self._solve_kkt(q, frame, M @ v_minus, np.zeros(len(self.axes)))
        return sol[: self.model.nv], sol[self.model.nv :]

    def position(self, q, frame: str) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.frame_id(frame)].translation.copy()


class _Polynomial:
    """An interval's control polynomial, fitted once (the integrator evaluates it hundreds of times)."""

    def __init__(self, times: np.ndarray, values: np.ndarray) -> None:
        self.t0 = times[0]
        self.coeffs = np.polyfit(times - self.t0, values, len(times) - 1)

    def __call__(self, t: float) -> np.ndarray:
        s = t - self.t0
        out = self.coeffs[0].copy()
        for c in self.coeffs[1:]:
            out = out * s + c
        return out


def verify_gait(
    gait,
    robot,
    clearance_height: float | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    samples: int = 8,
) -> dict[str, Any]:
    """A report of how well ``gait`` is a real periodic motion of ``robot`` (see module docstring)."""
    spec = gait.spec
    tr = make_transcription(spec.scheme, spec.intervals, spec.degree or 4)
    contact = ContactModel(robot)
    stance, swing = robot.description.feet
    nq = robot.nq
    if clearance_height is None:
        clearance_height = robot.description.clearance_height
    state_errors, violations = [], _Violations(clearance_height if spec.swing_clearance else None)
    x_end = None
    for k in range(tr.intervals):
        s = tr.interval_slice(k)
        c = tr.nodes_of(k, control=True)
        control = _Polynomial(gait.times[c], gait.u[c])

        def rhs(t, x, control=control):
            a, _ = contact.forward(x[:nq], x[nq:], control(t), stance)
            return np.concatenate([x[nq:], a])

        x0 = np.concatenate([gait.q[s][0], gait.v[s][0]])
        t0, t1 = gait.times[s][0], gait.times[s][-1]
        dense = np.linspace(t0, t1, samples + 1)
        sim = solve_ivp(rhs, (t0, t1), x0, method="DOP853", rtol=rtol, atol=atol, t_eval=dense)
        if not sim.success:
            return {"max_state_error": np.inf, "failure": f"simulation failed: {sim.message}"}
        x_end = sim.y[:, -1]
        target = np.concatenate([gait.q[s][-1], gait.v[s][-1]])
        state_errors.append(float(np.max(np.abs(x_end - target))))
        for t, x in zip(sim.t, sim.y.T, strict=True):
            violations.check(contact, robot, spec, gait, t, x, control(t))
    report = {
        "max_state_error": max(state_errors),
        "interval_state_errors": state_errors,
        **_periodicity(contact, robot, gait, x_end),
        **violations.report(),
    }
    report.update(_impact_validity(contact, robot, gait))
    return report


class _Violations:
    """The worst violation of each path constraint seen along the simulated motion."""

    def __init__(self, clearance_height: float | None) -> None:
        self.worst: dict[str, float] = {}
        self.clearance_height = clearance_height

    def _note(self, name: str, amount: float) -> None:
        self.worst[name] = max(self.worst.get(name, 0.0), float(amount))

    def check(self, contact, robot, spec, gait, t, x, u) -> None:
        nq = robot.nq
        q, v = x[:nq], x[nq:]
        _, lam = contact.forward(q, v, u, robot.description.feet[0])
        normal, tangential = lam[-1], lam[:-1]
        self._note("normal_force", max(0.0, -normal))
        self._note("friction", max(0.0, np.linalg.norm(tangential) - spec.friction * normal))
        self._note("torque", max(0.0, np.max(np.abs(u)) - spec.torque_limit))
        q_lo, q_hi = robot.position_bounds()
        v_lo, v_hi = robot.velocity_bounds()
        self._note("position", max(0.0, np.max(q_lo - q), np.max(q - q_hi)))
        self._note("velocity", max(0.0, np.max(v_lo - v), np.max(v - v_hi)))
        if self.clearance_height is not None:
            tau = t / gait.step_time
            floor = self.clearance_height * 4.0 * tau * (1.0 - tau)
            height = contact.position(q, robot.description.feet[1])[2]
            self._note("clearance", max(0.0, floor - height))

    def report(self) -> dict[str, Any]:
        return {"max_violation": max(self.worst.values(), default=0.0), "violations": self.worst}


def _periodicity(contact, robot, gait, x_minus) -> dict[str, Any]:
    """Impact map and relabelling of the simulated pre-impact state, against the initial state."""
    nq = robot.nq
    q_minus, v_minus = x_minus[:nq], x_minus[nq:]
    v_plus, _ = contact.impact(q_minus, v_minus, robot.description.feet[1])
    S = robot.symmetry
    q0 = S @ q_minus
    q0[robot.forward_index] -= gait.step_length
    x0 = np.concatenate([q0, S @ v_plus])
    error = np.max(np.abs(x0 - np.concatenate([gait.q[0], gait.v[0]])))
    return {"periodicity_error": float(error)}


def _impact_validity(contact, robot, gait) -> dict[str, Any]:
    """Does the impact push on the ground, and does the trailing foot leave it?"""
    q, v_minus = gait.q[-1], gait.v[-1]
    stance, swing = robot.description.feet
    v_plus, impulse = contact.impact(q, v_minus, swing)
    liftoff = float((contact.jacobian(q, stance) @ v_plus)[-1])
    normal = float(impulse[-1])
    tangential = float(np.linalg.norm(impulse[:-1]))
    return {
        "impact_normal_impulse": normal,
        "trailing_foot_liftoff_velocity": liftoff,
        "impact_friction_ratio": tangential / normal if normal > 0 else float("inf"),
        "impact_valid": bool(normal >= -TOLERANCE and liftoff >= -TOLERANCE),
        "impact_model_error": float(np.max(np.abs(v_plus - gait.v_plus))),
    }
