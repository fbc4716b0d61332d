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

import math
import os
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from gaitopt.model.configuration import relabel
from gaitopt.problem.transcription import make_transcription

TOLERANCE = 1e-7  # what counts as a violation, in the constraint's own units


@dataclass(frozen=True)
class Tolerance:
    """What a gait must meet to count as *verified*: a true periodic motion of the robot.

    Why these numbers: ``state`` bounds the forward-simulated minus optimized state (q and v) at
    every point of every interval; ``periodicity`` the impact-and-relabel map of the simulated
    pre-impact state against the initial state. Path constraints are held between the points with
    margins relative to their scale: ``torque`` × the torque limit, ``force`` × the robot's weight
    (normal force and friction), ``velocity`` × the (smallest) velocity limit, and position bounds
    within the state tolerance.

    Why a velocity margin relative to the limit, like the torque's: a velocity limit is an actuator
    limit as the torque limit is. Held within the state tolerance instead (1e-3 rad/s against 10
    rad/s, 0.01 %), 46 of the 100 swing-angle gaits of the study grid went on refining after a
    round whose only miss was an overshoot of 1-4e-3 rad/s between the points, onto meshes of up
    to 160 intervals (measured, serial sweep of the line: 582 s; 271 s with this margin).
    """

    state: float = 1e-3
    periodicity: float = 1e-4
    torque: float = 0.01
    force: float = 0.01
    velocity: float = 0.01

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"tolerance {name} must be a finite number > 0, got {value!r}")

    @classmethod
    def at(cls, state: float) -> Tolerance:
        """The default margins with a state tolerance ``state`` (periodicity ten times tighter)."""
        return cls(state=float(state), periodicity=float(state) / 10.0)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


DEFAULT_TOLERANCE = Tolerance()


def assess(
    report: dict[str, Any], spec, robot, tolerance: Tolerance = DEFAULT_TOLERANCE
) -> list[str]:
    """Why a verification ``report`` misses ``tolerance`` (an empty list: it meets it).

    Each reason names the quantity, its value and its bound, so a user sees what to change."""
    reasons = []
    if "failure" in report:
        return [str(report["failure"])]
    checks = [
        ("state error", report.get("max_state_error", math.inf), tolerance.state),
        ("periodicity error", report.get("periodicity_error", math.inf), tolerance.periodicity),
    ]
    allowed = margins(spec, robot, tolerance)
    for name, amount in report.get("violations", {}).items():
        checks.append((f"{name.replace('_', ' ')} violation", amount, allowed.get(name, 0.0)))
    for name, value, bound in checks:
        if not (value is not None and value <= bound):
            reasons.append(f"{name} {_show(value)} > {bound:.3g}")
    if spec.impact_validity and not report.get("impact_valid", False):
        reasons.append("impact not valid (normal impulse < 0 or trailing foot does not lift off)")
    return reasons


def margins(spec, robot, tolerance: Tolerance) -> dict[str, float]:
    """How far each path constraint may be violated between the points, in its own units."""
    weight = robot_weight(robot)
    _, v_hi = robot.velocity_bounds(spec.velocity_limit)
    return {
        "torque": tolerance.torque * spec.torque_limit,
        "normal_force": tolerance.force * weight,
        "friction": tolerance.force * weight,
        "position": tolerance.state,
        "velocity": tolerance.velocity * float(np.min(v_hi)),
        "clearance": tolerance.state,
        "posture": tolerance.state,  # rad: a base's tilt or heading past its bound
        "swing_height": tolerance.state,  # m: the swing foot above its ceiling
    }


def robot_weight(robot) -> float:
    """m g of the whole robot (N): the scale of its contact forces."""
    gravity = float(np.linalg.norm(robot.model.gravity.linear))
    return gravity * sum(inertia.mass for inertia in robot.model.inertias)


def _show(value) -> str:
    return "missing" if value is None else f"{value:.3g}"


def mark(report: dict[str, Any], spec, robot, tolerance: Tolerance, success: bool) -> None:
    """Record in ``report`` the tolerance asked, whether the gait met it, and if not why."""
    reasons = [] if success else ["the solver did not converge"]
    reasons += assess(report, spec, robot, tolerance)
    report["tolerance"] = tolerance.to_dict()
    report["verified"] = not reasons
    report["verified_reasons"] = reasons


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

    def _fill_kkt(self, K: np.ndarray, q, frame: str) -> None:
        """``K`` = [M −Jᵀ; J 0] at ``q`` (M from crba, J of ``frame``)."""
        nv = self.model.nv
        K[:nv, :nv] = pin.crba(self.model, self.data, q)  # upper triangle only
        K[self._lower] = K[self._lower[1], self._lower[0]]
        J = self.jacobian(q, frame)
        K[nv:, :nv] = J
        K[:nv, nv:] = -J.T

    def _solve_kkt(self, q, frame: str, top: np.ndarray, bottom: np.ndarray) -> np.ndarray:
        """Solve [M −Jᵀ; J 0] [x; y] = [top; bottom]."""
        nv = self.model.nv
        self._fill_kkt(self._kkt, q, frame)
        self._rhs[:nv], self._rhs[nv:] = top, bottom
        return np.linalg.solve(self._kkt, self._rhs)

    def _forward_rhs(self, q, v, u, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """The right-hand side of the forward KKT system: B u − b, and −J̇ v of ``frame``."""
        model, data = self.model, self.data
        b = pin.nonLinearEffects(model, data, q, v)
        pin.forwardKinematics(model, data, q, v, self._zero)
        drift = pin.getFrameClassicalAcceleration(
            model, data, self.frame_id(frame), pin.LOCAL_WORLD_ALIGNED
        ).linear[self.axes]
        return self.B @ u - b, -drift

    def forward(self, q, v, u, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """Acceleration and contact force with ``frame`` held still: the KKT system."""
        sol = self._solve_kkt(q, frame, *self._forward_rhs(q, v, u, frame))
        return sol[: self.model.nv], sol[self.model.nv :]

    def forces(self, qs, vs, us, frame: str) -> np.ndarray:
        """Contact forces of :meth:`forward` at many states at once (rows of ``qs``, ``vs``,
        ``us``): the KKT systems are filled one by one and solved in one batched call (per
        call, ``np.linalg.solve`` costs more than solving a walker's small system)."""
        nv = self.model.nv
        K = np.zeros((len(qs), *self._kkt.shape))
        rhs = np.zeros((len(qs), len(self._rhs)))
        for i, (q, v, u) in enumerate(zip(qs, vs, us, strict=True)):
            self._fill_kkt(K[i], q, frame)
            rhs[i, :nv], rhs[i, nv:] = self._forward_rhs(q, v, u, frame)
        return np.linalg.solve(K, rhs[..., None])[:, nv:, 0]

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


#: Wall-clock seconds one verification may integrate (``GAITOPT_VERIFY_SECONDS`` overrides it).
#: Why: a model whose dynamics blow up (e.g. a negative mass) drives DOP853 to ever smaller steps;
#: past the budget the report says "simulation failed" instead of the process hanging.
VERIFY_SECONDS = 120.0


class _OverBudget(RuntimeError):
    pass


def _deadline() -> float:
    return time.monotonic() + float(os.environ.get("GAITOPT_VERIFY_SECONDS", VERIFY_SECONDS))


def verify_gait(
    gait,
    robot,
    clearance_height: float | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    samples: int = 8,
    engine: str = "pinocchio",
) -> dict[str, Any]:
    """A report of how well ``gait`` is a real periodic motion of ``robot`` (see module docstring).

    ``engine`` integrates the intervals: ``"pinocchio"`` (numeric Pinocchio in SciPy's DOP853, the
    most independent check) or ``"casadi"`` (the symbolic Pinocchio dynamics, all intervals at
    once in SUNDIALS' CVODES; several times faster, for sweeps). Both check constraints between
    the points with numeric Pinocchio; the test suite holds the two engines to each other.
    Tolerances default to 1e-10 (pinocchio) and 1e-8 (casadi; where CVODES gives up, pinocchio
    takes over). Why 1e-8: at 1e-9 CVODES gave up on the study grid's 128-interval swing-angle
    gaits, after 0.6 s where 1e-8 takes 0.11 s; the state errors the two report agree to 4e-4 of
    their value (measured at TL 0.3, 0.5, 0.75), far inside any tolerance a gait is held to.
    """
    spec = gait.spec
    tr = make_transcription(spec.scheme, spec.intervals, spec.degree or 4)
    contact = ContactModel(robot)
    if clearance_height is None:
        clearance_height = robot.description.clearance_height
    simulate = {"pinocchio": _simulate_pinocchio, "casadi": _simulate_casadi}
    if engine not in simulate:
        raise ValueError(f"unknown verification engine {engine!r}; choose 'pinocchio' or 'casadi'")
    if robot.nq != robot.nv:
        engine = "pinocchio"  # the stacked CVODES model is Euclidean; a manifold uses the chart
    default_tol = 1e-10 if engine == "pinocchio" else 1e-8
    rtol, atol = rtol or default_tol, atol or default_tol
    try:
        times, states, controls = simulate[engine](gait, robot, tr, contact, rtol, atol, samples)
    except RuntimeError as exc:
        if engine == "pinocchio":
            return {"max_state_error": np.inf, "failure": f"simulation failed: {exc}"}
        return verify_gait(gait, robot, clearance_height, samples=samples, engine="pinocchio")
    # Simulated minus optimized state at every point of each interval but its first (where the
    # simulation starts): (N, points - 1, nx). Interior points matter: LGR is far more accurate
    # at interval ends (order 2d-1) than inside (order d+1), and the gait's data is all of them.
    at_points = _point_samples(tr, samples)[1:]
    optimized = np.array(
        [
            [_state(gait, tr.interval_slice(k).start + j + 1) for j in range(len(at_points))]
            for k in range(tr.intervals)
        ]
    )
    deviation = np.abs(states[:, at_points] - optimized)
    errors = deviation.max(axis=(1, 2)).tolist()
    nq = robot.nq
    violations = _Violations(clearance_height if spec.swing_clearance else None)
    violations.check_all(contact, robot, spec, gait, times, states, controls)
    report = {
        "max_state_error": max(errors),
        "max_position_error": float(deviation[..., :nq].max()),
        "max_velocity_error": float(deviation[..., nq:].max()),
        "max_end_error": float(deviation[:, -1].max()),
        "interval_state_errors": errors,
        "engine": engine,
        **_periodicity(contact, robot, gait, states[-1, -1]),
        **violations.report(),
    }
    report.update(_impact_validity(contact, robot, gait))
    return report


def local_grid(tr, samples: int) -> np.ndarray:
    """Local times in [0, 1] where each interval's simulation is sampled: even samples for the
    path constraints, and the interval's own points, where the optimized state is compared."""
    return np.unique(np.concatenate([np.linspace(0.0, 1.0, samples + 1), tr.tau]).round(12))


def _point_samples(tr, samples: int) -> list[int]:
    grid = local_grid(tr, samples)
    return [int(np.argmin(np.abs(grid - t))) for t in tr.tau]


def _control(gait, tr, k: int) -> _Polynomial:
    """Interval k's control polynomial, through its control nodes."""
    nodes = tr.nodes_of(k, control=True)
    return _Polynomial(gait.times[nodes], gait.u[nodes])


def _state(gait, j: int) -> np.ndarray:
    return np.concatenate([gait.q[j], gait.v[j]])


def _simulate_pinocchio(gait, robot, tr, contact, rtol, atol, samples):
    """Each interval from its own first point, numeric Pinocchio dynamics, SciPy DOP853.

    Returns times (N, G), states (N, G, nx) and controls (N, G, nu) on :func:`local_grid`."""
    nq, nv, stance = robot.nq, robot.nv, robot.description.feet[0]
    model = robot.model
    times, states, controls = [], [], []
    deadline = _deadline()
    for k in range(tr.intervals):
        s = tr.interval_slice(k)
        control = _control(gait, tr, k)
        # The state is [ξ; v] in the chart at the interval's first configuration q_s (q = q_s ⊕ ξ,
        # ξ̇ = ∂difference(q_s, q)/∂q · v), which is plain [q − q_s; v] for a Euclidean model.
        q_s = gait.q[s.start]

        def rhs(t, x, control=control, q_s=q_s):
            if time.monotonic() > deadline:
                raise _OverBudget("over the verification time budget (GAITOPT_VERIFY_SECONDS)")
            q, v = pin.integrate(model, q_s, x[:nv]), x[nv:]
            a, _ = contact.forward(q, v, control(t), stance)
            if nq != nv:
                v = pin.dDifference(model, q_s, q, pin.ARG1) @ v
            return np.concatenate([v, a])

        t0, t1 = gait.times[s][0], gait.times[s][-1]
        dense = np.clip(t0 + (t1 - t0) * local_grid(tr, samples), t0, t1)  # rounding stays inside
        sim = solve_ivp(
            rhs,
            (t0, t1),
            np.concatenate([np.zeros(nv), gait.v[s.start]]),
            method="DOP853",
            rtol=rtol,
            atol=atol,
            t_eval=dense,
        )
        if not sim.success:
            raise RuntimeError(sim.message)
        times.append(sim.t)
        q = np.array([pin.integrate(model, q_s, xi) for xi in sim.y[:nv].T])
        states.append(np.hstack([q, sim.y[nv:].T]))
        controls.append([control(t) for t in sim.t])
    return np.array(times), np.array(states), np.array(controls)


def _simulate_casadi(gait, robot, tr, contact, rtol, atol, samples):
    """All intervals at once: one CVODES run of the stacked interval ODEs in local time."""
    sim = _stacked_simulator(robot, tr, samples, rtol, atol)
    N, nx = tr.intervals, 2 * robot.nq
    h = gait.step_time * tr.mesh_of(gait.times)  # each interval's length
    X0 = np.stack([_state(gait, tr.interval_slice(k).start) for k in range(N)], axis=1)
    U = np.stack([gait.u[tr.nodes_of(k, control=True)].ravel() for k in range(N)], axis=1)
    try:
        out = sim(x0=X0.ravel(order="F"), p=np.concatenate([U.ravel(order="F"), h]))
    except RuntimeError as exc:
        raise RuntimeError(str(exc).splitlines()[-1]) from exc
    local = local_grid(tr, samples)
    xf = np.array(out["xf"]).reshape(nx, N, len(local) - 1, order="F")  # (nx, N, G-1)
    states = np.concatenate([X0.T[:, None, :], xf.transpose(1, 2, 0)], axis=1)
    times = gait.times[[tr.interval_slice(k).start for k in range(N)]][:, None] + h[:, None] * local
    polynomials = [_control(gait, tr, k) for k in range(N)]
    controls = np.array([[polynomials[k](t) for t in times[k]] for k in range(N)])
    return times, states, controls


_SIMULATORS: dict[tuple, Any] = {}


def _stacked_simulator(robot, tr, samples: int, rtol: float, atol: float):
    """A CVODES integrator of every interval's constrained dynamics, built once per resolution."""
    key = (robot.name, tuple(sorted(robot.parameters.items())), repr(tr), samples, rtol, atol)
    if key in _SIMULATORS:
        return _SIMULATORS[key]
    import casadi as ca

    from gaitopt.model.kinematics import Kinematics

    nq, nv, nu, N = robot.nq, robot.nv, robot.nu, tr.intervals
    kin, dyn, B = Kinematics(robot), robot.dynamics, ca.DM(robot.actuation)
    q, v, u = ca.SX.sym("q", nq), ca.SX.sym("v", nv), ca.SX.sym("u", nu)
    # a = M⁻¹(Bu + Jᵀλ − b) with λ from J a + J̇v = 0; M⁻¹ applied through ABA (affine in τ).
    J = kin.contact_jacobian(kin.stance, q)
    free = dyn.aba(q, v, B @ u)
    zero = dyn.aba(q, ca.SX.zeros(nv), ca.SX.zeros(nv))
    MinvJT = ca.horzcat(*[dyn.aba(q, ca.SX.zeros(nv), J[i, :].T) - zero for i in range(J.shape[0])])
    lam = ca.solve(J @ MinvJT, -(kin.contact_drift(kin.stance, q, v) + J @ free))
    accel = ca.Function("accel", [q, v, u], [free + MinvJT @ lam])
    nodes = tr.tau[tr.local_control_nodes()]
    s = ca.SX.sym("s")
    basis = [
        np.prod([(s - nodes[m]) / (nodes[r] - nodes[m]) for m in range(len(nodes)) if m != r])
        for r in range(len(nodes))
    ]
    X = ca.SX.sym("X", 2 * nv, N)
    Uc = ca.SX.sym("U", nu * len(nodes), N)
    h = ca.SX.sym("h", 1, N)  # interval lengths: local time s in [0, 1] is t = t_k + h_k s
    U_s = sum(basis[r] * Uc[r * nu : (r + 1) * nu, :] for r in range(len(nodes)))
    A = accel.map(N)(X[:nq, :], X[nq:, :], U_s)
    dae = {
        "x": ca.vec(X),
        "p": ca.vertcat(ca.vec(Uc), ca.vec(h)),
        "t": s,
        "ode": ca.vec(ca.repmat(h, 2 * nv, 1) * ca.vertcat(X[nq:, :], A)),
    }
    grid = local_grid(tr, samples)[1:]
    sim = ca.integrator(
        "verify",
        "cvodes",
        dae,
        0.0,
        grid,
        {
            "abstol": atol,
            "reltol": rtol,
            "max_num_steps": 2000,  # fail fast: a looser tolerance or the other engine takes over
            "disable_internal_warnings": True,
            # the swing phase is not stiff: Adams with fixed-point iterations needs no Jacobian
            "linear_multistep_method": "adams",
            "nonlinear_solver_iteration": "functional",
        },
    )
    _SIMULATORS[key] = sim
    return sim


class _Violations:
    """The worst violation of each path constraint along the simulated motion, per interval.

    Why all samples at once: the contact force at each sample needs numeric Pinocchio (a loop),
    but the bound checks are array comparisons; checked sample by sample in Python, they took
    60 % of a sweep's verification (measured: 0.15 s of which 0.09 s, 80-interval gaits)."""

    def __init__(self, clearance_height: float | None) -> None:
        self.worst: dict[str, float] = {}
        self.per_interval: dict[str, list[float]] = {}
        self.clearance_height = clearance_height

    def _note(self, name: str, excess: np.ndarray) -> None:
        """``excess``: (intervals, samples) amounts by which one constraint is exceeded (a
        negative amount is no violation)."""
        rows = np.max(np.maximum(excess, 0.0), axis=1)
        self.per_interval[name] = [float(r) for r in rows]
        self.worst[name] = float(rows.max(initial=0.0))

    def check_all(self, contact, robot, spec, gait, times, states, controls) -> None:
        """Check every sample: ``times`` (N, G), ``states`` (N, G, nx), ``controls`` (N, G, nu)."""
        nq = robot.nq
        stance, swing = robot.description.feet
        q, v, u = states[..., :nq], states[..., nq:], controls
        flat_q, flat_v = q.reshape(-1, nq), v.reshape(-1, robot.nv)
        lam = contact.forces(flat_q, flat_v, u.reshape(-1, u.shape[-1]), stance)
        lam = lam.reshape(*times.shape, -1)
        normal, tangential = lam[..., -1], np.linalg.norm(lam[..., :-1], axis=-1)
        self._note("normal_force", -normal)
        self._note("friction", tangential - spec.friction * normal)
        # each actuator's excess on the scale of torque_limit (its margin: tolerance.torque x it)
        limits = spec.torque_limits_of(robot.description.actuated)
        self._note("torque", np.max((np.abs(u) - limits) * (spec.torque_limit / limits), axis=-1))
        q_lo, q_hi = robot.position_bounds(spec.position_bounds)
        v_lo, v_hi = robot.velocity_bounds(spec.velocity_limit)
        self._note("position", np.max(np.maximum(q_lo - q, q - q_hi), axis=-1))
        self._note("velocity", np.max(np.maximum(v_lo - v, v - v_hi), axis=-1))
        self._posture(robot, spec, flat_q, times.shape)
        ceiling = (getattr(spec, "posture", {}) or {}).get("swing_height")
        if self.clearance_height is None and ceiling is None:
            return
        # the swing foot's height at every sample, once for the clearance and the ceiling
        height = np.array([contact.position(qi, swing)[2] for qi in flat_q]).reshape(times.shape)
        self._ceiling(spec, height)
        if self.clearance_height is not None:
            tau = times / gait.step_time
            from gaitopt.model.kinematics import clearance_floor

            floor = clearance_floor(self.clearance_height, tau)
            self._note("clearance", floor - height)

    def _ceiling(self, spec, height: np.ndarray) -> None:
        """The swing foot above its ceiling (``spec.posture["swing_height"]``, m), from its
        ``height`` (intervals, samples) by numeric Pinocchio; nothing for a spec without one."""
        ceiling = (getattr(spec, "posture", {}) or {}).get("swing_height")
        if ceiling is not None:
            self._note("swing_height", height - ceiling)

    def _posture(self, robot, spec, flat_q: np.ndarray, shape: tuple) -> None:
        """A free-flyer base's tilt and heading past their bounds (rad), numeric Pinocchio's."""
        bounds = getattr(spec, "posture", {}) or {}
        if "tilt" not in bounds and "yaw" not in bounds:
            return
        from gaitopt.model.posture import angles

        tilt, heading = angles(robot, flat_q)
        excess = np.full(tilt.shape, -np.inf)
        if "tilt" in bounds:
            excess = np.maximum(excess, tilt - np.radians(bounds["tilt"]))
        if "yaw" in bounds:
            limit = np.radians(bounds["yaw"]) + abs(getattr(spec, "turning", 0.0))
            excess = np.maximum(excess, np.abs(heading) - min(limit, np.radians(89.0)))
        self._note("posture", excess.reshape(shape))

    def report(self) -> dict[str, Any]:
        return {
            "max_violation": max(self.worst.values(), default=0.0),
            "violations": self.worst,
            "interval_violations": self.per_interval,
        }


def _periodicity(contact, robot, gait, x_minus) -> dict[str, Any]:
    """Impact map and relabelling of the simulated pre-impact state, against the initial state."""
    nq = robot.nq
    q_minus, v_minus = x_minus[:nq], x_minus[nq:]
    v_plus, _ = contact.impact(q_minus, v_minus, robot.description.feet[1])
    q0 = relabel(robot, q_minus, gait.step_length, getattr(gait.spec, "step_width", 0.0))
    dq = pin.difference(robot.model, gait.q[0], q0)
    error = max(np.max(np.abs(dq)), np.max(np.abs(robot.symmetry @ v_plus - gait.v[0])))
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
