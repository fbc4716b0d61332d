"""Configuration-space (Lie group) operations of a robot: charts, manifold defects, mirror maps.

Why a module of its own: a quaternion free-flyer has ``nq = nv + 1`` coordinates on a curved space,
so "q(t) − q(0)" and "q̇ = v" are wrong there. Every place that steps, differences or mirrors a
configuration asks this module, which works through the model's own ``integrate``/``difference``
(the symbolic Pinocchio functions, or numeric Pinocchio for verification). For a Euclidean model
(every planar robot) all of it reduces to plain subtraction, and the gait problem keeps its linear
defects unchanged.

The collocation chart: on each interval with first point q₀, the configuration is the polynomial
ξ(t) = difference(q₀, q(t)) in the tangent space at q₀ (a chart, exact for any joint type), and
ξ̇ = D(q₀, q) v with D = ∂ difference(q₀, q ⊕ ε)/∂ε at ε = 0, which is the identity for revolute
and prismatic joints and Pinocchio's Jlog6 for the free-flyer. The scheme's defects are then

    A @ [ξ_i] = h B @ [D(q₀, q_i) v_i]        (and the usual linear defects on v, a),

which are the transcription's own equations in the chart: same order, no Euler angles, and no
singularity as long as an interval turns the base by less than π.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np
import pinocchio as pin

from gaitopt.model.symmetry import configuration_symmetry


class ConfigurationSpace:
    """A robot's configuration manifold, as CasADi functions (and numeric helpers)."""

    def __init__(self, robot, chart: str = "auto") -> None:
        self.robot = robot
        self.model = robot.model
        self.nq, self.nv = robot.nq, robot.nv
        #: True when q lives in R^nq with q̇ = v (all planar robots): then nothing here is needed.
        self.euclidean = self.nq == self.nv
        dyn = robot.dynamics
        self.integrate: ca.Function = dyn.integrate
        self.difference: ca.Function = dyn.difference
        q0, q1 = ca.SX.sym("q0", self.nq), ca.SX.sym("q1", self.nq)
        v, eps = ca.SX.sym("v", self.nv), ca.SX.sym("eps", self.nv)
        moved = dyn.difference(q0, dyn.integrate(q1, eps))
        D = ca.substitute(ca.jacobian(moved, eps), eps, ca.SX.zeros(self.nv))
        #: (q0, q1, v) -> ξ̇: the rate of the chart coordinate ξ = difference(q0, q1) under v at q1.
        self.chart_rate = ca.Function(
            "chart_rate", [q0, q1, v], [D @ v], ["q0", "q1", "v"], ["xi_dot"]
        )
        self.quaternions = _quaternion_slices(self.model)
        #: The chart the defects use: "joint" (per joint type, polynomial: see :func:`joint_chart`)
        #: where every joint has one, else "pinocchio" (difference/integrate, exp6/log6).
        if chart not in ("auto", "joint", "pinocchio"):
            raise ValueError(f"unknown chart {chart!r}; choose 'auto', 'joint' or 'pinocchio'")
        has_joint_chart = joint_chart(self.model, q0, q1, v) is not None
        if chart == "joint" and not has_joint_chart:
            raise ValueError("a joint of this model has no joint chart; use chart='pinocchio'")
        self.chart = "joint" if chart != "pinocchio" and has_joint_chart else "pinocchio"
        if self.chart == "joint":
            xi, rate = joint_chart(self.model, q0, q1, v)
            self.chart_point = ca.Function("chart_point", [q0, q1], [xi], ["q0", "q1"], ["xi"])
            self.chart_point_rate = ca.Function(
                "chart_point_rate", [q0, q1, v], [rate], ["q0", "q1", "v"], ["xi_dot"]
            )
        else:
            self.chart_point, self.chart_point_rate = self.difference, self.chart_rate

    # --- the gait problem's hooks ----------------------------------------------------------------
    def defects(self, tr, Q: ca.SX, V: ca.SX, A: ca.SX, h) -> list[ca.SX]:
        """Collocation defects of [q; v] on the manifold, one column per interval (see module doc).

        ``h`` is the interval length, or a sequence of one length per interval."""
        if self.euclidean:
            return tr.defects(ca.vertcat(Q, V), ca.vertcat(V, A), h)
        Am, Bm = ca.DM(tr.A), ca.DM(tr.B)
        out = []
        for k in range(tr.intervals):
            s = tr.interval_slice(k)
            hk = h[k] if isinstance(h, Sequence) or (hasattr(h, "numel") and h.numel() > 1) else h
            q0 = Q[:, s.start]
            xi = [ca.SX.zeros(self.nv)] + [
                self.chart_point(q0, Q[:, i]) for i in range(s.start + 1, s.stop)
            ]
            rate = [self.chart_point_rate(q0, Q[:, i], V[:, i]) for i in range(s.start, s.stop)]
            rq = ca.horzcat(*xi) @ Am.T - hk * (ca.horzcat(*rate) @ Bm.T)
            rv = V[:, s] @ Am.T - hk * (A[:, s] @ Bm.T)
            out.append(ca.vec(ca.vertcat(rq, rv)))
        return out

    def unit_norms(self, q) -> ca.SX:
        """|quaternion|² − 1 of each quaternion in q (empty for a Euclidean model)."""
        return ca.vertcat(*[ca.sumsqr(q[s]) - 1.0 for s in self.quaternions])

    def mismatch(self, q_target, q):
        """A residual that is zero iff q = q_target: the tangent difference on a manifold."""
        if self.euclidean:
            return q - q_target
        return self.difference(q_target, q)

    # --- numeric helpers ------------------------------------------------------------------------
    def interpolate(self, qa: np.ndarray, qb: np.ndarray, s: float) -> np.ndarray:
        return pin.interpolate(self.model, qa, qb, float(s))

    def numeric_difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        return pin.difference(self.model, q0, q1)

    def normalize(self, Q: np.ndarray) -> np.ndarray:
        """Q (nq × P or nq,) with each quaternion scaled to unit norm (a resampled guess)."""
        Q = np.array(Q, dtype=float)
        for s in self.quaternions:
            Q[s] /= np.linalg.norm(Q[s], axis=0, keepdims=True)
        return Q


def joint_chart(model: pin.Model, q0, q, v) -> tuple[ca.SX, ca.SX] | None:
    """A cheap exact chart around q0, joint by joint: (ξ(q0, q), ξ̇(q0, q, v)), or None if a joint
    has none here.

    Why not Pinocchio's difference: its free-flyer chart is SE(3)'s log, whose derivatives dominate
    the NLP's Hessian (measured on Bolt: 153k of ~180k instructions per interval). The same
    manifold has polynomial charts: for a free-flyer (world position p, unit quaternion a, body
    velocity (v, ω)) ξ = (p − p0, 2 vec(a0⁻¹ ⊗ a)), with ṗ = R(a) v and, for r = a0⁻¹ ⊗ a,
    d/dt 2 vec(r) = w_r ω + vec(r) × ω — exact, no Euler angles, valid while an interval turns
    the base by less than π. Revolute and prismatic joints: ξ = q − q0, ξ̇ = v."""
    xi, rate = [], []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        iq, iv = joint.idx_q, joint.idx_v
        if joint.nq == joint.nv:
            xi.append(q[iq : iq + joint.nq] - q0[iq : iq + joint.nq])
            rate.append(v[iv : iv + joint.nv])
        elif joint.nq == 7 and joint.nv == 6:
            a0, a = q0[iq + 3 : iq + 7], q[iq + 3 : iq + 7]
            r_vec, r_w = _quaternion_product(_conjugate(a0), a)
            omega = v[iv + 3 : iv + 6]
            xi += [q[iq : iq + 3] - q0[iq : iq + 3], 2.0 * r_vec]
            rate += [_rotation(a) @ v[iv : iv + 3], r_w * omega + ca.cross(r_vec, omega)]
        else:
            return None
    return ca.vertcat(*xi), ca.vertcat(*rate)


def _conjugate(a):
    return ca.vertcat(-a[0], -a[1], -a[2], a[3])


def _quaternion_product(a, b) -> tuple[ca.SX, ca.SX]:
    """(vector, scalar) parts of a ⊗ b for quaternions stored (x, y, z, w) as Pinocchio does."""
    va, wa, vb, wb = a[:3], a[3], b[:3], b[3]
    return wa * vb + wb * va + ca.cross(va, vb), wa * wb - ca.dot(va, vb)


def _rotation(a) -> ca.SX:
    """The rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = a[0], a[1], a[2], a[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def _quaternion_slices(model: pin.Model) -> list[slice]:
    """Where each quaternion sits in q: free-flyer (nq 7) and spherical (nq 4) joints."""
    out = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq == 7 and joint.nv == 6:
            out.append(slice(joint.idx_q + 3, joint.idx_q + 7))
        elif joint.nq == 4 and joint.nv == 3:
            out.append(slice(joint.idx_q, joint.idx_q + 4))
    return out


def relabel(robot, q_end, step_length, step_width=0.0, heading=0.0):
    """The configuration a step ends in, seen as the next step's start: mirrored (legs swapped)
    and moved back by one step, so the new stance foot is at the origin again. Works on numbers
    and on CasADi expressions alike (``heading`` too may be a CasADi symbol).

    Why (TL, W): the swing foot lands at (TL, −W); mirrored it is at (TL, W). With a ``heading``
    ψ (rad, about the vertical, positive to the left) the next step's frame is also turned by ψ
    about the new stance foot: the end is seen from that frame (:func:`turn`), then mirrored.
    So a left-stance step turning +ψ is followed by a right-stance step whose own (mirrored)
    frame turns −ψ: constant turning is periodic over two steps (see :mod:`gaitopt.solving.stride`)."""
    if not _is_symbolic(heading) and float(heading) == 0.0:
        return _relabel_straight(robot, q_end, step_length, step_width)
    Sq = configuration_symmetry(robot)
    seen = turn(robot, q_end, heading, (step_length, -step_width))
    if isinstance(seen, np.ndarray):
        return Sq @ seen
    return ca.DM(Sq) @ seen


def _relabel_straight(robot, q_end, step_length, step_width):
    Sq = configuration_symmetry(robot)
    shift = np.zeros(robot.nq)
    shift[robot.forward_index] = 1.0
    lateral = np.zeros(robot.nq)
    if "base_y" in robot.coordinate_names:
        lateral[robot.config_index("base_y")] = 1.0
    if isinstance(q_end, np.ndarray):
        return Sq @ q_end - step_length * shift - step_width * lateral
    return ca.DM(Sq) @ q_end - step_length * ca.DM(shift) - step_width * ca.DM(lateral)


def turn(robot, q, heading, pivot=(0.0, 0.0)):
    """q seen from a frame turned by ``heading`` (rad) about the vertical through ``pivot`` (x, y):
    the base pose M becomes Z⁻¹ M with Z = (Rz(heading), pivot); joints are unchanged, and so is
    the base velocity (Pinocchio's is in the body frame). Numbers or CasADi expressions.

    Why only the free-flyer: a yaw exists only for a 3D base; a planar model has none, and is
    refused (:func:`check_turning`)."""
    base = check_turning(robot, heading)
    numeric = isinstance(q, np.ndarray) and not _is_symbolic(heading)
    qs = ca.DM(q) if isinstance(q, np.ndarray) else q
    c, s = ca.cos(heading), ca.sin(heading)
    p = qs[base : base + 3]
    dx, dy = p[0] - pivot[0], p[1] - pivot[1]
    position = ca.vertcat(c * dx + s * dy, -s * dx + c * dy, p[2])
    half = ca.vertcat(0, 0, -ca.sin(heading / 2.0), ca.cos(heading / 2.0))  # Rz(heading)⁻¹
    vec, w = _quaternion_product(half, qs[base + 3 : base + 7])
    parts = [qs[:base], position, vec, w, qs[base + 7 :]]
    out = ca.vertcat(*[part for part in parts if part.numel()])
    return np.array(ca.DM(out)).ravel() if numeric else out


def check_turning(robot, heading) -> int:
    """Where the free-flyer base sits in q; ValueError naming the problem if ``robot`` cannot
    turn (a planar model has no yaw) or ``heading`` is not a finite number."""
    if not _is_symbolic(heading) and not np.isfinite(float(heading)):
        raise ValueError(f"turning must be a finite angle in radians, got {heading!r}")
    model = robot.model
    joint = model.joints[1] if model.njoints > 1 else None
    if joint is None or not (joint.nq == 7 and joint.nv == 6):
        raise ValueError(
            f"robot {robot.name!r} has no free-flyer base, so no yaw to turn: its turning must be "
            "0 (turning needs root_joint = 'free-flyer')"
        )
    return int(joint.idx_q)


def _is_symbolic(value) -> bool:
    return isinstance(value, ca.SX | ca.MX)
