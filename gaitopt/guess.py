"""Initial guesses: a robot-agnostic default, and resampling an earlier gait onto a new grid.

The default guess is three poses found by small inverse-kinematics problems — trailing foot at −TL,
feet together (swing foot raised if clearance is required), swing foot at +TL, stance foot always at
the origin — joined piecewise linearly over a step time ``T0``. Nothing about the robot is assumed
beyond its description, so the same guess starts the compass and a knee'd walker.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from gaitopt.problem import BuiltProblem


def nominal_pose(robot) -> np.ndarray:
    """Zero for every coordinate, clipped into its position bounds."""
    lo, hi = robot.position_bounds()
    return np.clip(np.zeros(robot.nq), lo, hi)


def _ik(built: BuiltProblem, swing_target: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """The pose closest to ``q_ref`` with the stance foot at the origin and the swing foot at target."""
    kin, robot = built.kin, built.problem.robot
    q = ca.SX.sym("q", robot.nq)
    axes = kin.axes
    g = ca.vertcat(
        kin.position(kin.stance, q)[axes], kin.position(kin.swing, q)[axes] - swing_target[axes]
    )
    # Prefer an upright hip above the stance foot: penalize distance to the reference pose.
    f = ca.sumsqr(q - q_ref)
    lo, hi = robot.position_bounds()
    solver = ca.nlpsol(
        "ik",
        "ipopt",
        {"x": q, "f": f, "g": g},
        {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"},
    )
    sol = solver(x0=q_ref, lbg=0, ubg=0, lbx=lo, ubx=hi)
    return np.array(sol["x"]).ravel()


def default_guess(built: BuiltProblem, step_length: float, step_time: float) -> np.ndarray:
    """A flat decision vector for ``built``: three IK poses joined linearly over ``step_time``."""
    prob, robot = built.problem, built.problem.robot
    q_ref = nominal_pose(robot)
    # Stand on the stance foot first so the reference has the hip above it.
    q_ref = _ik(built, np.array([0.0, 0.0, 0.0]), q_ref)
    lift = 1.5 * prob.clearance_height if prob.swing_clearance else 0.0
    poses = [
        _ik(built, np.array([-step_length, 0.0, 0.0]), q_ref),
        _ik(built, np.array([0.0, 0.0, lift]), q_ref),
        _ik(built, np.array([step_length, 0.0, 0.0]), q_ref),
    ]
    tau = built.tau
    Q = np.array([np.interp(tau, [0.0, 0.5, 1.0], [p[i] for p in poses]) for i in range(robot.nq)])
    V = np.gradient(Q, tau * step_time, axis=1)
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
    x.put(w, "v_plus", gait.v_plus)
    x.put(w, "impulse", gait.impulse)
    return w
