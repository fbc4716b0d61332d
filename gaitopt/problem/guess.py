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

from gaitopt.model.symmetry import q_index_of_v
from gaitopt.problem.formulation import BuiltProblem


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
    for i, k in q_index_of_v(robot.model).items():
        if i >= root_nv:
            lo[i], hi[i] = lo_q[k] - q_ref[k], hi_q[k] - q_ref[k]
    return lo, hi


def _join(built: BuiltProblem, poses: list[np.ndarray], step_time: float, tau: np.ndarray):
    """Q (nq × P) and V (nv × P) of the poses joined at τ = 0, ½, 1: piecewise linear, or piecewise
    geodesic (constant body velocity) on a manifold."""
    robot, config = built.problem.robot, built.config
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
    built: BuiltProblem,
    step_length: float,
    step_time: float,
    step_width: float = 0.0,
    mesh: np.ndarray | None = None,
) -> np.ndarray:
    """A flat decision vector for ``built`` on ``mesh`` (uniform if None): three IK poses joined
    over ``step_time``."""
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
    Q, V = _join(built, poses, step_time, built.points(mesh))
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
    if robot.description.consistent_guess:
        consistent_efforts(built, w, built.points(mesh) * step_time)
    return w


def consistent_efforts(built: BuiltProblem, w: np.ndarray, times: np.ndarray) -> None:
    """Set the accelerations, torques and contact forces of the guess ``w`` (in place) from its
    motion: a = dv/dt at the points, then at each point the torques u and stance-foot forces λ
    that best explain RNEA(q, v, a) = B u + Jᵀ λ (least squares: an underactuated base may not
    be explained exactly).

    Why: with zeros there, every dynamics defect starts at the size of the gravity torques and
    IPOPT spends its first iterations reconciling them. Measured on the core prototype (TL 0.3,
    W 0.2, effort, from the default guess): 151 iterations (11.0 s) -> 50 (1.7 s), the same
    verified optimum; the passive core at TL 0.2 verified at a lower cost (87.9 against an
    unverified 99.9). Bolt took more iterations with it (61 -> 114), the compass about as many:
    hence a choice of the robot description (``consistent_guess``), not the default."""
    x, robot, kin = built.x, built.problem.robot, built.kin
    Q, V = x.get(w, "q"), x.get(w, "v")
    A = np.gradient(V, times, axis=1)
    B = np.asarray(robot.actuation, dtype=float)
    U, L = np.zeros((robot.nu, len(times))), np.zeros((robot.ncontact, len(times)))
    for j in range(len(times)):
        tau = np.asarray(robot.dynamics.rnea(Q[:, j], V[:, j], A[:, j]), dtype=float).ravel()
        J = np.asarray(kin.contact_jacobian(kin.stance, Q[:, j]), dtype=float)
        effort = np.linalg.lstsq(np.hstack([B, J.T]), tau, rcond=None)[0]
        U[:, j], L[:, j] = effort[: robot.nu], effort[robot.nu :]
    x.put(w, "a", A)
    x.put(w, "u", U)
    x.put(w, "lam", L)


def resample_gait(
    built: BuiltProblem, gait, step_time: float | None = None, mesh: np.ndarray | None = None
) -> np.ndarray:
    """A flat decision vector for ``built`` on ``mesh`` from an earlier gait (any scheme,
    resolution or mesh).

    Why resample by normalized time: a neighbour's step time differs, but the shape of its motion is
    the best guess we have; the scheme's own interpolant is used between the old points.
    """
    from gaitopt.problem.transcription import make_transcription

    spec = gait.spec
    old = make_transcription(spec.scheme, spec.intervals, spec.degree or 4)
    T = float(step_time or gait.step_time)
    t_new = built.points(mesh) * gait.step_time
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


#: Constraint blocks defined at one point each (``name[j]``): their multipliers scale with the
#: point's quadrature weight, like the running cost they balance.
_POINTWISE = ("dynamics", "contact", "normal_force", "friction", "clearance")


def transfer_multipliers(old: BuiltProblem, gait, new: BuiltProblem, mesh: np.ndarray):
    """IPOPT multipliers for ``new`` on ``mesh`` from ``gait`` solved on ``old`` (same scheme).

    Why bother: a refined mesh re-solved from a resampled primal alone starts IPOPT from scratch
    (tens of iterations); with multipliers close to the solution's it starts near it. Multipliers
    of a collocation NLP are quadrature-weighted costates, so: pointwise constraints' multipliers
    are divided by the old points' weights, interpolated in time and multiplied by the new
    weights; defect multipliers are divided by the scheme's local weights the same way;
    constraints of the same size everywhere (impact, periodicity) are copied; the others
    (bounds between the points, control jumps) start at zero. Returns (lam_x, lam_g)."""
    t_old, t_new = gait.times / gait.step_time, new.points(mesh)
    lam_x_old, lam_g_old = gait.warm["lam_x"], gait.warm["lam_g"]
    lam_x = np.zeros(new.x.size)
    for name, (_, shape) in new.x.blocks.items():
        values = old.x.get(lam_x_old, name)
        if len(shape) == 2:
            values = np.array([np.interp(t_new, t_old, row) for row in values])
        new.x.put(lam_x, name, values)
    w_old = old.transcription.quadrature(old.transcription.mesh_of(gait.times))
    w_new = new.transcription.quadrature(mesh)
    old_rows = {name: (a, b) for name, a, b in old.g.names}
    lam_g = np.zeros(new.g.size)
    for base in _POINTWISE:
        per_point = (
            [lam_g_old[slice(*old_rows[f"{base}[{j}]"])] for j in range(old.n_points)]
            if f"{base}[0]" in old_rows
            else None
        )
        if per_point is None or f"{base}[0]" not in {n for n, _, _ in new.g.names}:
            continue
        rows = np.array(per_point)  # (P_old, m)
        scaled = rows[1:] / w_old[1:, None]
        for j in range(new.n_points):
            block = new.constraint_block(f"{base}[{j}]")
            if j == 0:
                lam_g[block] = rows[0]
            else:
                lam_g[block] = w_new[j] * np.array(
                    [np.interp(t_new[j], t_old[1:], scaled[:, i]) for i in range(rows.shape[1])]
                )
    _transfer_defects(old, gait, new, mesh, lam_g_old, lam_g, old_rows)
    for name, a, b in new.g.names:
        if "[" not in name and name in old_rows and old_rows[name][1] - old_rows[name][0] == b - a:
            lam_g[a:b] = lam_g_old[slice(*old_rows[name])]
    return lam_x, lam_g


def _transfer_defects(old, gait, new, mesh, lam_g_old, lam_g, old_rows) -> None:
    """Defect multipliers: per collocation row, divided by its local weight, interpolated."""
    tr_old, tr_new = old.transcription, new.transcription
    m_old, m_new = tr_old.A.shape[0], tr_new.A.shape[0]

    def row_times(tr, times, m):
        # each defect row belongs to the point it collocates (LGR), else the interval's centre
        local = tr.tau[1:] if m == len(tr.tau) - 1 else np.full(m, 0.5)
        starts = times[:: tr.per_interval][: tr.intervals]
        ends = times[:: tr.per_interval][1:]
        return (starts[:, None] + (ends - starts)[:, None] * local[None, :]).ravel()

    def local_weights(tr, m):
        return tr.weights[1:] if m == len(tr.tau) - 1 else np.ones(m)

    rows = old_rows["defect[0]"]
    nx = (rows[1] - rows[0]) // m_old  # the defected state's size (2 nv on a manifold)
    old_values = (
        np.concatenate(
            [
                lam_g_old[slice(*old_rows[f"defect[{k}]"])].reshape(m_old, nx)
                for k in range(tr_old.intervals)
            ]
        )
        / np.tile(local_weights(tr_old, m_old), tr_old.intervals)[:, None]
    )
    t_old = row_times(tr_old, gait.times / gait.step_time, m_old)
    t_new = row_times(tr_new, new.points(mesh), m_new)
    new_values = np.array([np.interp(t_new, t_old, old_values[:, i]) for i in range(nx)]).T
    new_values *= np.tile(local_weights(tr_new, m_new), tr_new.intervals)[:, None]
    for k in range(tr_new.intervals):
        lam_g[new.constraint_block(f"defect[{k}]")] = new_values[
            k * m_new : (k + 1) * m_new
        ].ravel()
