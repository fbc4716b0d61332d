"""The compass URDF's Pinocchio dynamics equal the seed study's closed-form equations.

Study coordinates q_s = [q_st, q_sw] (q_st = hip_a, q_sw = hip_b, absolute leg angles from the
vertical, positive with the hip ahead of the foot); the stance foot foot_a is pinned at the origin:

    D_s q̈ + C_s q̇ + G_s = [0, 1]ᵀ u,    [F_T, F_N] = D12ᵀ q̈ + C1 q̇ + [0, 2 m g].

The floating model (q = [base_x, base_z, hip_a, hip_b], base = hip) is put in the same state: hip at
r(sin q_st, cos q_st), its velocity by differentiating that, hip_a = q_st, hip_b = q_sw. The pinned
foot is the contact constraint solved in KKT form,

    [M  −Jᵀ] [a]   [B u − b]
    [J   0 ] [λ] = [ −J̇ v  ],

J the world-aligned linear rows (x, z) of foot_a's Jacobian and J̇v its classical acceleration at
a = 0, so M a + b = B u + Jᵀ λ: λ is the force the ground exerts on the foot, in world x and z.

Sign conventions (checked here, not assumed): the study's [F_T, F_N] is that same force — F_T along
+x (the walking direction, the side a positive angle tilts the hip towards), F_N along +z (up), so
standing still gives F_N = 2 m g and F_T = 0. No sign flip is needed between λ and [F_T, F_N].

Everything is checked twice: with numeric Pinocchio, and with gaitopt's symbolic functions
(symbolic_dynamics), at seeded random states and for several leg lengths and masses.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from gaitopt import load_robot, symbolic_dynamics

RTOL = 1e-9
PARAMETERS = [(1.0, 5.0), (1.3, 4.0), (0.8, 7.5)]  # (leg_length r, leg_mass m)


def close(actual, expected, rtol=RTOL):
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    scale = max(1.0, float(np.max(np.abs(expected))))
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale)


# --- the study's equations ---------------------------------------------------------------------


class Study:
    """The study's closed forms; work on floats (numpy) and on casadi SX alike via ``lib``."""

    def __init__(self, r: float, m: float, g: float, lib=np):
        self.r, self.m, self.g, self.lib = r, m, g, lib

    def _mat(self, rows):
        if self.lib is np:
            return np.array(rows, dtype=float)
        return ca.vertcat(*[ca.horzcat(*row) for row in rows])

    def D(self, q):
        r, m, cos = self.r, self.m, self.lib.cos
        c = -m / 2 * r**2 * cos(q[0] - q[1])
        return self._mat([[5 / 4 * m * r**2, c], [c, m / 4 * r**2]])

    def C(self, q, dq):
        r, m, sin = self.r, self.m, self.lib.sin
        s = m / 2 * r**2 * sin(q[0] - q[1])
        return self._mat([[0 * s, -s * dq[1]], [s * dq[0], 0 * s]])

    def G(self, q):
        r, m, g, sin = self.r, self.m, self.g, self.lib.sin
        return self._mat([[-3 / 2 * m * g * r * sin(q[0])], [1 / 2 * m * g * r * sin(q[1])]])

    def D12(self, q):
        r, m, sin, cos = self.r, self.m, self.lib.sin, self.lib.cos
        return self._mat(
            [
                [3 / 2 * m * r * cos(q[0]), -3 / 2 * m * r * sin(q[0])],
                [-1 / 2 * m * r * cos(q[1]), 1 / 2 * m * r * sin(q[1])],
            ]
        )

    def C1(self, q, dq):
        r, m, sin, cos = self.r, self.m, self.lib.sin, self.lib.cos
        return self._mat(
            [
                [-3 / 2 * m * r * dq[0] * sin(q[0]), 1 / 2 * m * r * dq[1] * sin(q[1])],
                [-3 / 2 * m * r * dq[0] * cos(q[0]), 1 / 2 * m * r * dq[1] * cos(q[1])],
            ]
        )

    def B(self):
        return self._mat([[0.0], [1.0]])

    def accel(self, q, dq, u):
        """q̈ = D⁻¹(B u − C q̇ − G)."""
        dq_col = self._col(dq)
        rhs = self.B() * u - self.C(q, dq) @ dq_col - self.G(q)
        if self.lib is np:
            return np.linalg.solve(self.D(q), rhs).ravel()
        return ca.solve(self.D(q), rhs)

    def force(self, q, dq, ddq):
        """[F_T, F_N] = D12ᵀ q̈ + C1 q̇ + [0, 2 m g]."""
        weight = self._mat([[0.0], [2 * self.m * self.g]])
        out = self.D12(q).T @ self._col(ddq) + self.C1(q, dq) @ self._col(dq) + weight
        return out.ravel() if self.lib is np else out

    def _col(self, x):
        if self.lib is np:
            return np.reshape(np.asarray(x, float), (2, 1))
        return x if isinstance(x, ca.SX) else ca.vertcat(*x)


# --- the floating model in the study's state -----------------------------------------------------


class Compass:
    def __init__(self, r: float, m: float, cache_dir):
        if (r, m) == (1.0, 5.0):
            self.robot = load_robot("compass")  # the shipped defaults
        else:
            self.robot = load_robot("compass", leg_length=r, leg_mass=m)
        self.model = self.robot.model
        self.data = self.model.createData()
        self.r, self.m = r, m
        self.g = -float(self.model.gravity.linear[2])
        self.study = Study(r, m, self.g)
        self.dyn = symbolic_dynamics(self.model, cache_dir)
        idx = self.robot.index
        self.i_x, self.i_z = idx("base_x"), idx("base_z")
        self.i_st, self.i_sw = idx("hip_a"), idx("hip_b")
        self.B = self.robot.actuation
        self.foot = self.model.getFrameId("foot_a")

    def state(self, qs, dqs, lib=np):
        """Floating (q, v) of study state (q_s, q̇_s), foot_a pinned at the origin."""
        r, sin, cos = self.r, lib.sin, lib.cos
        entries_q = {
            self.i_x: r * sin(qs[0]),
            self.i_z: r * cos(qs[0]),
            self.i_st: qs[0],
            self.i_sw: qs[1],
        }
        entries_v = {
            self.i_x: r * cos(qs[0]) * dqs[0],
            self.i_z: -r * sin(qs[0]) * dqs[0],
            self.i_st: dqs[0],
            self.i_sw: dqs[1],
        }
        order = range(self.model.nv)
        if lib is np:
            return np.array([entries_q[i] for i in order]), np.array([entries_v[i] for i in order])
        return ca.vertcat(*[entries_q[i] for i in order]), ca.vertcat(
            *[entries_v[i] for i in order]
        )

    def T(self, qs):
        """∂q/∂q_s (nv × 2): the pinned foot's map from study to floating velocities."""
        t = np.zeros((self.model.nv, 2))
        t[self.i_x, 0] = self.r * np.cos(qs[0])
        t[self.i_z, 0] = -self.r * np.sin(qs[0])
        t[self.i_st, 0] = 1.0
        t[self.i_sw, 1] = 1.0
        return t

    def kkt_numeric(self, q, v, u):
        """(a, λ) of the pinned-foot contact from numeric Pinocchio."""
        model, data = self.model, self.data
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        b = pin.nonLinearEffects(model, data, q, v)
        jac = pin.computeFrameJacobian(model, data, q, self.foot, pin.LOCAL_WORLD_ALIGNED)[[0, 2]]
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        drift = pin.getFrameClassicalAcceleration(
            model, data, self.foot, pin.LOCAL_WORLD_ALIGNED
        ).linear[[0, 2]]
        n = model.nv
        kkt = np.block([[mass, -jac.T], [jac, np.zeros((2, 2))]])
        rhs = np.concatenate([self.B @ np.atleast_1d(u) - b, -drift])
        sol = np.linalg.solve(kkt, rhs)
        return sol[:n], sol[n:]

    def kkt_symbolic(self) -> ca.Function:
        """(q_s, q̇_s, u) -> (a, λ, foot position) through gaitopt's symbolic functions."""
        dyn = self.dyn
        qs, dqs, u = ca.SX.sym("qs", 2), ca.SX.sym("dqs", 2), ca.SX.sym("u", 1)
        q, v = self.state(qs, dqs, lib=ca)
        mass = dyn.mass_matrix(q)
        b = dyn.nonlinear_effects(q, v)
        jac = dyn.frame_jacobian("foot_a")(q)[[0, 2], :]
        drift = dyn.frame_drift("foot_a")(q, v)[[0, 2]]
        kkt = ca.blockcat([[mass, -jac.T], [jac, ca.SX.zeros(2, 2)]])
        sol = ca.solve(kkt, ca.vertcat(ca.DM(self.B) @ u - b, -drift))
        n = self.model.nv
        foot = dyn.frame_placement("foot_a")(q)[0]
        return ca.Function("kkt", [qs, dqs, u], [sol[:n], sol[n:], foot])


@pytest.fixture(scope="module", params=PARAMETERS, ids=[f"r{r}_m{m}" for r, m in PARAMETERS])
def compass(request, tmp_path_factory) -> Compass:
    r, m = request.param
    return Compass(r, m, tmp_path_factory.mktemp("compass_cache"))


def random_study_states(seed: int, n: int = 6):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-1.2, 1.2, 2), 2.0 * rng.standard_normal(2), 5.0 * rng.standard_normal()


# --- tests -------------------------------------------------------------------------------------


def test_model_is_the_study_compass(compass: Compass):
    """The xacro parameters arrive: total mass 2m, legs of length r, gravity 9.81 down."""
    model, data = compass.model, compass.data
    assert compass.g == pytest.approx(9.81)
    assert sum(inertia.mass for inertia in model.inertias) == pytest.approx(2 * compass.m)
    q, _ = compass.state(np.array([0.3, -0.4]), np.zeros(2))
    pin.framesForwardKinematics(model, data, q)
    hip = data.oMf[model.getFrameId("hip")].translation
    close(data.oMf[compass.foot].translation, np.zeros(3))  # the mapping pins foot_a
    foot_b = data.oMf[model.getFrameId("foot_b")].translation
    close(foot_b, hip - compass.r * np.array([np.sin(-0.4), 0.0, np.cos(-0.4)]))
    close(compass.B.ravel(), np.eye(model.nv)[compass.i_sw])  # the one actuator: hip_b


def test_reduced_matrices_equal_study(compass: Compass):
    """Projected on the pinned-foot coordinates, Pinocchio's M, gravity and B are D_s, G_s and
    [0, 1]ᵀ: D_s = Tᵀ M T, G_s = Tᵀ g(q), C_s q̇ = Tᵀ (b(q, v) − g(q) + M Ṫ q̇)."""
    model, data, study = compass.model, compass.data, compass.study
    for qs, dqs, _ in random_study_states(seed=1):
        q, v = compass.state(qs, dqs)
        t = compass.T(qs)
        t_dot_dq = np.zeros(model.nv)  # Ṫ q̇: the hip's centripetal term
        t_dot_dq[compass.i_x] = -compass.r * np.sin(qs[0]) * dqs[0] ** 2
        t_dot_dq[compass.i_z] = -compass.r * np.cos(qs[0]) * dqs[0] ** 2
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        gravity = pin.computeGeneralizedGravity(model, data, q)
        b = pin.nonLinearEffects(model, data, q, v)
        close(t.T @ mass @ t, study.D(qs))
        close(t.T @ gravity, study.G(qs).ravel())
        close(t.T @ (b - gravity + mass @ t_dot_dq), study.C(qs, dqs) @ dqs)
        close(t.T @ compass.B, study.B())


def test_contact_dynamics_equal_study_numeric(compass: Compass):
    """Numeric Pinocchio KKT: q̈ of hip_a, hip_b = D_s⁻¹(B u − C_s q̇ − G_s), λ = [F_T, F_N], and
    the base moves as the pinned hip must."""
    study, r = compass.study, compass.r
    for qs, dqs, u in random_study_states(seed=2):
        q, v = compass.state(qs, dqs)
        a, force = compass.kkt_numeric(q, v, u)
        ddqs = study.accel(qs, dqs, u)
        close(a[[compass.i_st, compass.i_sw]], ddqs)
        close(force, study.force(qs, dqs, ddqs))
        # the study's equation of motion itself, with Pinocchio's accelerations
        lhs = study.D(qs) @ a[[compass.i_st, compass.i_sw]] + study.C(qs, dqs) @ dqs
        close(lhs + study.G(qs).ravel(), [0.0, u])
        base = [
            r * (np.cos(qs[0]) * ddqs[0] - np.sin(qs[0]) * dqs[0] ** 2),
            -r * (np.sin(qs[0]) * ddqs[0] + np.cos(qs[0]) * dqs[0] ** 2),
        ]
        close(a[[compass.i_x, compass.i_z]], base)


def test_contact_dynamics_equal_study_symbolic(compass: Compass):
    """The same KKT built from gaitopt's symbolic functions (SX), compared at random states and also
    as a symbolic function against the study's closed forms written in casadi."""
    kkt = compass.kkt_symbolic()
    study_sx = Study(compass.r, compass.m, compass.g, lib=ca)
    qs, dqs, u = ca.SX.sym("qs", 2), ca.SX.sym("dqs", 2), ca.SX.sym("u", 1)
    ddqs = study_sx.accel(qs, dqs, u)
    study_fn = ca.Function("study", [qs, dqs, u], [ddqs, study_sx.force(qs, dqs, ddqs)])
    for qs_n, dqs_n, u_n in random_study_states(seed=3):
        a, force, foot = (np.asarray(x).ravel() for x in kkt(qs_n, dqs_n, u_n))
        close(foot, np.zeros(3))
        expected_ddqs = compass.study.accel(qs_n, dqs_n, u_n)
        close(a[[compass.i_st, compass.i_sw]], expected_ddqs)
        close(force, compass.study.force(qs_n, dqs_n, expected_ddqs))
        s_ddqs, s_force = (np.asarray(x).ravel() for x in study_fn(qs_n, dqs_n, u_n))
        close(s_ddqs, expected_ddqs)  # the casadi transcription of the study is the study
        close(s_force, force)
        # and the symbolic KKT equals the numeric one
        q, v = compass.state(qs_n, dqs_n)
        a_num, force_num = compass.kkt_numeric(q, v, u_n)
        close(a, a_num)
        close(force, force_num)


def test_standing_still_carries_the_weight(compass: Compass):
    """Legs vertical, at rest, no torque: no motion, F_T = 0 and F_N = 2 m g (sign convention)."""
    q, v = compass.state(np.zeros(2), np.zeros(2))
    a, force = compass.kkt_numeric(q, v, 0.0)
    weight = 2 * compass.m * compass.g
    close(a, np.zeros(compass.model.nv))
    close(force, [0.0, weight])
    close(compass.study.force(np.zeros(2), np.zeros(2), np.zeros(2)), [0.0, weight])
    _, force_sym, _ = compass.kkt_symbolic()(np.zeros(2), np.zeros(2), 0.0)
    close(np.asarray(force_sym).ravel(), [0.0, weight])


def test_tangential_force_sign(compass: Compass):
    """Leaning forward (q_st > 0) at rest, the stance leg pushes the hip forward and up: the hip's
    acceleration has a +x part, supplied by the ground, so F_T > 0 — the study's F_T is along +x."""
    qs = np.array([0.4, 0.4])  # both legs parallel, leaning forward
    q, v = compass.state(qs, np.zeros(2))
    a, force = compass.kkt_numeric(q, v, 0.0)
    ddqs = compass.study.accel(qs, np.zeros(2), 0.0)
    assert ddqs[0] > 0  # falls forward
    assert force[0] > 0 and force[1] > 0
    close(force, compass.study.force(qs, np.zeros(2), ddqs))
    # Newton for the whole body: λ + total weight = total mass × COM acceleration
    total = 2 * compass.m
    data = compass.data
    pin.centerOfMass(compass.model, data, q, v, a)
    close(force, total * data.acom[0][[0, 2]] + [0.0, total * compass.g])
