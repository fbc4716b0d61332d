"""Initial guesses: a robot-agnostic default, and resampling an earlier gait onto a new grid.

The default guess is three poses found by small inverse-kinematics problems — trailing foot at −TL,
feet together (swing foot raised if clearance is required), swing foot at +TL, stance foot always at
the origin — joined piecewise linearly over a step time ``T0``. Nothing about the robot is assumed
beyond its description, so the same guess starts the compass and a knee'd walker.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from gaitopt.configuration import _q_index_of_v
from gaitopt.problem import BuiltProblem


def nominal_pose(robot) -> np.ndarray:
    """Pinocchio's neutral pose (zero angles, identity base) with the description's ``nominal``
    coordinates set, clipped into the position bounds."""
    q = pin.neutral(robot.model)
    for name, value in robot.description.nominal.items():
        q[robot.config_index(name)] = value
    lo, hi = robot.position_bounds()
    return np.clip(q, lo, hi)


def _ik(built: BuiltProblem, swing_target: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """The pose closest to ``q_ref`` with the stance foot at the origin and the swing foot at target.

    The unknown is a tangent step dq from q_ref (q = q_ref ⊕ dq), so a quaternion base stays on
    its manifold; for a Euclidean model that is q = q_ref + dq."""
    kin, robot, config = built.kin, built.problem.robot, built.config
    dq = ca.SX.sym("dq", robot.nv)
    q = q_ref + dq if config.euclidean else config.integrate(q_ref, dq)
    axes = kin.axes
    g = ca.vertcat(
        kin.position(kin.stance, q)[axes], kin.position(kin.swing, q)[axes] - swing_target[axes]
    )
    # Prefer an upright hip above the stance foot: penalize distance to the reference pose.
    f = ca.sumsqr(dq)
    lo, hi = _tangent_bounds(robot, q_ref)
    solver = ca.nlpsol(
        "ik",
        "ipopt",
        {"x": dq, "f": f, "g": g},
        {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"},
    )
    sol = solver(x0=np.zeros(robot.nv), lbg=0, ubg=0, lbx=lo, ubx=hi)
    step = np.array(sol["x"]).ravel()
    return q_ref + step if config.euclidean else pin.integrate(robot.model, q_ref, step)


def _tangent_bounds(robot, q_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position bounds as bounds on a tangent step from q_ref (a free-flyer's base is left free)."""
    lo_q, hi_q = robot.position_bounds()
    if robot.nq == robot.nv:
        return lo_q - q_ref, hi_q - q_ref
    lo, hi = np.full(robot.nv, -np.inf), np.full(robot.nv, np.inf)
    root_nv = (
        robot.model.joints[1].nv if robot.model.joints[1].nq != robot.model.joints[1].nv else 0
    )
    for i, k in _q_index_of_v(robot.model).items():
        if i >= root_nv:
            lo[i], hi[i] = lo_q[k] - q_ref[k], hi_q[k] - q_ref[k]
    return lo, hi


def _join(built: BuiltProblem, poses: list[np.ndarray], step_time: float):
    """Q (nq × P) and V (nv × P) of the poses joined at τ = 0, ½, 1: piecewise linear, or piecewise
    geodesic (constant body velocity) on a manifold."""
    tau, robot, config = built.tau, built.problem.robot, built.config
    knots = [0.0, 0.5, 1.0]
    if config.euclidean:
        Q = np.array([np.interp(tau, knots, [p[i] for p in poses]) for i in range(robot.nq)])
        return Q, np.gradient(Q, tau * step_time, axis=1)
    Q, V = np.zeros((robot.nq, len(tau))), np.zeros((robot.nv, len(tau)))
    for j, t in enumerate(tau):
        k = 0 if t < 0.5 else 1
        s = (t - knots[k]) / 0.5
        Q[:, j] = config.interpolate(poses[k], poses[k + 1], s)
        V[:, j] = config.numeric_difference(poses[k], poses[k + 1]) / (0.5 * step_time)
    return Q, V


def default_guess(
    built: BuiltProblem, step_length: float, step_time: float, step_width: float = 0.0
) -> np.ndarray:
    """A flat decision vector for ``built``: three IK poses joined over ``step_time``."""
    prob, robot = built.problem, built.problem.robot
    q_ref = nominal_pose(robot)
    # Stand on the stance foot first so the reference has the hip above it.
    q_ref = _ik(built, np.array([0.0, -step_width, 0.0]), q_ref)
    lift = 1.5 * prob.clearance_height if prob.swing_clearance else 0.0
    poses = [
        _ik(built, np.array([-step_length, -step_width, 0.0]), q_ref),
        _ik(built, np.array([0.0, -step_width, lift]), q_ref),
        _ik(built, np.array([step_length, -step_width, 0.0]), q_ref),
    ]
    Q, V = _join(built, poses, step_time)
    w = np.zeros(built.x.size)
    x = built.x
    x.put(w, "T", step_time)
    x.put(w, "q", Q)
    x.put(w, "v", V)
    x.put(w, "a", 0.0)
    x.put(w, "u", 0.0)
    weight = robot.model.gravity.linear[2] * -sum(i.mass for i in robot.model.inertias)
    lam = np.zeros((robot.ncontact, built.n_points))
    lam[-1, :] = weight
    x.put(w, "lam", lam)
    x.put(w, "v_plus", robot.symmetry.T @ V[:, 0])
    x.put(w, "impulse", 0.0)
    return w


def resample_gait(built: BuiltProblem, gait, step_time: float | None = None) -> np.ndarray:
    """A flat decision vector for ``built`` from an earlier gait (any scheme or resolution).

    Why resample by normalized time: a neighbour's step time differs, but the shape of its motion is
    the best guess we have; the scheme's own interpolant is used between the old points.
    """
    from gaitopt.transcription import make_transcription

    spec = gait.spec
    old = make_transcription(spec.scheme, spec.intervals, spec.degree or 4)
    T = float(step_time or gait.step_time)
    t_new = built.tau * gait.step_time
    x = built.x
    w = np.zeros(x.size)
    x.put(w, "T", T)
    for name in ("q", "v", "a", "u", "lam"):
        values = getattr(gait, name)
        x.put(w, name, old.interpolate(t_new, gait.times, values, control=name == "u").T)
    x.put(w, "q", built.config.normalize(x.get(w, "q")))  # back onto the manifold
    x.put(w, "v_plus", gait.v_plus)
    x.put(w, "impulse", gait.impulse)
    return w
