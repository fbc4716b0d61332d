"""The left/right mirror map of a robot's state, and the checks that it can relabel a step.

Why a module of its own, below the robot: loading a robot checks its mirror map, and that needs
only numbers (NumPy and numeric Pinocchio), not the symbolic configuration space
(:mod:`gaitopt.model.configuration`) that steps and differences configurations in the NLP.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from gaitopt.model.errors import RobotError

#: Random configurations :func:`check_reflection` mirrors, and how far (rad or m) each
#: coordinate is moved from the neutral pose in them.
MIRROR_SAMPLES, MIRROR_SPREAD = 4, 0.7
#: A frame is where the mirror image of its partner is to this distance, relative to the robot's
#: size (m).
MIRROR_TOLERANCE = 1e-6
#: The reflection across the walking plane (x forward, z up): y -> -y.
REFLECTION = np.diag([1.0, -1.0, 1.0])


def configuration_symmetry(robot, S: np.ndarray | None = None) -> np.ndarray:
    """S_q (nq × nq): the mirror map on configurations, from the velocity map S (nv × nv; the
    robot's by default).

    Why it follows from S: positions and revolute angles mirror like their velocities; a base
    quaternion's vector part is an axial vector, exactly like the base angular velocity, so it takes
    the angular velocity's signs (its scalar part is unchanged). Checked for being a reflection or
    a rotation by :func:`check_mirror`."""
    S = robot.symmetry if S is None else S
    model = robot.model
    if robot.nq == robot.nv:
        return S
    q_of_v = q_index_of_v(model)
    Sq = np.zeros((robot.nq, robot.nq))
    for i, j in zip(*np.nonzero(S), strict=True):
        Sq[q_of_v[i], q_of_v[j]] = S[i, j]
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq == 7 and joint.nv == 6:
            Sq[joint.idx_q + 6, joint.idx_q + 6] = 1.0  # the scalar part (Pinocchio: x, y, z, w)
    return Sq


def q_index_of_v(model: pin.Model) -> dict[int, int]:
    """Configuration index of each velocity index (a free-flyer's angular rates → quaternion x, y, z)."""
    out = {}
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq == 7 and joint.nv == 6:
            out.update({joint.idx_v + i: joint.idx_q + i for i in range(6)})
        elif joint.nq == joint.nv:
            out.update({joint.idx_v + i: joint.idx_q + i for i in range(joint.nv)})
    return out


def check_mirror(robot, source: str) -> None:
    """Raise ValueError naming the problem if the robot's mirror map cannot relabel its steps."""
    S = robot.symmetry
    if not np.allclose(S @ S, np.eye(robot.nv)):
        bad = [robot.coordinate_names[i] for i in np.nonzero(np.diag(S @ S) != 1.0)[0]]
        raise RobotError(
            f"{source}: the mirror map is not an involution (mirroring twice changes "
            f"{', '.join(bad)}); negate both or neither of each swapped pair"
        )
    if robot.description.root_joint != "free-flyer":
        return
    d = robot.description
    if not d.swap and not d.negate:
        raise RobotError(
            f"{source}: a free-flyer robot needs a mirror map: add [symmetry] swap = [[left, right], "
            "...] and negate = ['base_y', 'base_wx', 'base_wz', <abduction/rotation joints>]"
        )
    base = np.diag(S)[:6]
    if np.any(S[:6, :6] != np.diag(base)):
        raise RobotError(f"{source}: the mirror map may only change signs of base coordinates")
    linear, angular = base[:3], base[3:]
    if not np.array_equal(angular, np.prod(linear) * linear):
        raise RobotError(
            f"{source}: the mirror map's base signs are not a reflection: with base linear signs "
            f"{linear.tolist()} the angular ones must be {(np.prod(linear) * linear).tolist()} "
            "(for a left/right mirror negate base_y, base_wx and base_wz)"
        )


def check_reflection(robot, source: str) -> None:
    """Raise :class:`RobotError` if the mirror map does not mirror the body: for a few random
    configurations q, every frame and every body's centre of mass at S_q q must sit where the
    reflection (y -> -y) of a partner is at q, and the stance foot's partner must be the swing
    foot. (Centres of mass too: a torso's frame sits on its joint's axis, so only its mass shows
    a wrong sign of that joint.)

    Why numerically: the map is given as coordinate names and signs, and a wrong joint sign (a hip
    roll's negation left out) still gives an involution with the right base signs; only the
    geometry shows it, and a step relabelled with it starts from a pose the robot was never in.
    Frames that are no mirror image of any frame even at the neutral pose (an off-centre sensor)
    are not held to it. When flipping the signs of one coordinate (or swapped pair) would mend
    the map, the error says which."""
    problem = _reflection_problem(robot, robot.symmetry)
    if problem is None:
        return
    hint = _sign_hint(robot)
    raise RobotError(
        f"{source}: the [symmetry] map does not mirror the robot across the walking plane: "
        f"{problem}{hint}"
    )


def _reflection_problem(robot, S: np.ndarray) -> str | None:
    """What is wrong with mirror map ``S`` in words (None: it mirrors every frame)."""
    model = robot.model
    data = model.createData()
    q0 = pin.neutral(model)
    rest = _points(model, data, q0)
    tol = MIRROR_TOLERANCE * max(1.0, float(np.abs(rest).max()))
    partner = _close(rest, rest @ REFLECTION, tol)
    checked = partner.any(axis=1)
    Sq = configuration_symmetry(robot, S)
    rng = np.random.default_rng(0)  # the same configurations every time: a reproducible answer
    for _ in range(MIRROR_SAMPLES):
        q = pin.integrate(model, q0, rng.uniform(-MIRROR_SPREAD, MIRROR_SPREAD, model.nv))
        here = _points(model, data, q)
        partner &= _close(_points(model, data, Sq @ q), here @ REFLECTION, tol)
    names = _point_names(model)
    off = [names[i] for i in np.nonzero(checked & ~partner.any(axis=1))[0]]
    if off:
        shown = ", ".join(off[:4]) + (f" and {len(off) - 4} more" if len(off) > 4 else "")
        return f"frames {shown} are not where the mirror image of any frame is"
    a, b = (names.index(foot) for foot in robot.description.feet)
    if not (partner[a, b] and partner[b, a]):
        feet = robot.description.feet
        return f"it does not carry foot {feet[0]!r} onto foot {feet[1]!r} (swap the legs' joints)"
    return None


def _points(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Every frame's position, then the centre of mass of every body that has mass."""
    pin.framesForwardKinematics(model, data, q)
    frames = [data.oMf[i].translation for i in range(model.nframes)]
    masses = [data.oMi[j].act(model.inertias[j].lever) for j in _massive(model)]
    return np.array(frames + masses)


def _point_names(model: pin.Model) -> list[str]:
    frames = [frame.name for frame in model.frames]
    return frames + [f"the centre of mass moved by {model.names[j]}" for j in _massive(model)]


def _massive(model: pin.Model) -> list[int]:
    return [j for j in range(1, model.njoints) if model.inertias[j].mass > 0]


def _close(a: np.ndarray, b: np.ndarray, tol: float) -> np.ndarray:
    """[i, j]: point i of ``a`` is within ``tol`` of point j of ``b``."""
    return np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2) <= tol


def _sign_hint(robot) -> str:
    """``; negate X and Y`` (or "do not negate") if flipping that one coordinate's (or swapped
    pair's) sign mends the map, else nothing."""
    S = robot.symmetry
    names = robot.coordinate_names
    negated = set(robot.description.negate)
    groups = {tuple(sorted({i, int(np.nonzero(S[i])[0][0])})) for i in range(robot.nv)}
    for group in sorted(groups):
        flipped = S.copy()
        flipped[list(group)] *= -1.0
        if _reflection_problem(robot, flipped) is None:
            who = " and ".join(names[i] for i in group)
            if all(names[i] in negated for i in group):
                return f"; the signs of {who} look wrong: remove them from [symmetry] negate"
            return f"; the signs of {who} look wrong: add them to [symmetry] negate"
    return ""
