"""The left/right mirror map of a robot's state, and the checks that it can relabel a step.

Why a module of its own, below the robot: loading a robot checks its mirror map, and that needs
only numbers (NumPy and numeric Pinocchio), not the symbolic configuration space
(:mod:`gaitopt.model.configuration`) that steps and differences configurations in the NLP.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from gaitopt.model.errors import RobotError


def configuration_symmetry(robot) -> np.ndarray:
    """S_q (nq × nq): the mirror map on configurations, from the velocity map S (nv × nv).

    Why it follows from S: positions and revolute angles mirror like their velocities; a base
    quaternion's vector part is an axial vector, exactly like the base angular velocity, so it takes
    the angular velocity's signs (its scalar part is unchanged). Checked for being a reflection or
    a rotation by :func:`check_mirror`."""
    S, model = robot.symmetry, robot.model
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
