"""How a robot's base may stand while it walks: tilt and heading bounds, a ceiling on the swing
foot, and the regularization terms that make a many-jointed robot's optimum well posed.

Why bounds on the rotation matrix, not on Euler angles: roll/pitch/yaw are singular at a pitch of
90° and their bounds couple; the base's z axis against the vertical (``cos(tilt) <= R[2, 2]``)
and its x axis against the walking direction (``|heading| <= yaw`` written as two rows linear in
``R[0, 0]`` and ``R[1, 0]``) are smooth everywhere and mean what a user expects.

Why two small terms beside the study's cost (reported apart from it, like refinement's control
smoothing): the study's costs see the swing leg or the torques only. On a robot with more joints
than the compass they leave motions free that no cost sees: the core prototype's light pelvis
pitches against its hips and core at thousands of rad/s² for nearly no torque (measured without
armature: 4100 rad/s², joint speeds on their bounds, state error 0.03-0.1 on any mesh). The
*posture* term (squared distance to the nominal pose) chooses among poses the cost does not tell
apart; the *acceleration* term (squared generalized accelerations) makes the nearly massless
motions cost what a heavier body's would, so the optimum is smooth and a mesh resolves it.
Both are normalised by the robot's scales (mass m, leg length ℓ, gravity g) into torque² units,
the effort cost's: (m g ℓ)² rad² and (m ℓ²)² (rad/s²)². The compass keeps the study's problem:
its default weights are zero.

Why a swing-foot ceiling (``swing_height``, the foot at most this high above the ground between
the ends of the step): the swing-angle cost rewards a swing leg swung far forward, which a
knee'd leg reaches by lifting its foot to the hip. Measured, Bolt at TL 0.1-0.3: the swing foot
peaked at 0.32-0.34 m, kicking forward to x = 0.4 m and back, on a leg of 0.51 m: verified, but
no walk. The default is a third of the leg (:data:`SWING_HEIGHT_SHARE`) for robots with more
joints than the compass; the compass keeps the study's problem (no ceiling: its swing-angle
optimum raises the foot 0.999 m, the study's own gait).
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

from gaitopt import inputs
from gaitopt.model.description import Posture, check_posture

#: Default bounds of a free-flyer base (degrees): an upright walker's torso.
DEFAULT_TILT = 20.0
DEFAULT_YAW = 20.0
#: Default weights of the posture and acceleration terms for robots with more joints than the
#: compass (see the module docstring); the compass's are zero.
DEFAULT_WEIGHT = 1e-3
DEFAULT_ACCELERATION = 1e-6
#: The acceleration term's default for a cost that does not penalise the torques (no ``effort``
#: in it: swing-angle, swing-velocity, constant). Why larger: such a cost leaves every motion
#: it does not measure free, torque-free or not. Measured, swing-velocity from the default guess:
#: Bolt (TL 0.2, W 0.127) state error 8.5 on the first mesh at 1e-6 (1354 s to verify, 64
#: intervals), 0.015 at 1e-5 (589 s), 0.028 after 33 iterations at 1e-4, the cost 0.257, 0.261,
#: 0.265; the core prototype (TL 0.3, W 0.2) 0.55 at 1e-6 (376 s to verify), 0.006 at 1e-4.
TORQUE_FREE_ACCELERATION = 1e-4
#: Default swing-foot ceiling, as a share of the leg length, for robots with more joints than
#: the compass (see the module docstring).
SWING_HEIGHT_SHARE = 1.0 / 3.0
#: Joints (besides the root) of the study's compass: robots with more get the default weights.
COMPASS_JOINTS = 2
_BASE_TRANSLATIONS = ("base_x", "base_y", "base_z")


def free_flyer(robot) -> int | None:
    """Where a quaternion free-flyer base sits in q, or None (a planar or fixed base)."""
    model = robot.model
    joint = model.joints[1] if model.njoints > 1 else None
    if joint is None or not (joint.nq == 7 and joint.nv == 6):
        return None
    return int(joint.idx_q)


def joint_count(robot) -> int:
    """Joints besides the root: what 'more joints than the compass' counts."""
    root = 0 if robot.description.root_joint == "fixed" else 1
    return sum(1 for j in range(1 + root, robot.model.njoints) if robot.model.joints[j].nv)


def resolve(
    robot, overrides: dict[str, Any] | Posture | None = None, cost: dict[str, float] | None = None
) -> dict[str, float]:
    """The posture a gait of ``robot`` is solved with: ``overrides`` (e.g. from the command
    line) over the robot's ``[posture]`` over the defaults (the acceleration term's depends on
    ``cost``, {term: weight}: see :data:`TORQUE_FREE_ACCELERATION`). Only what applies is in the
    dict: ``tilt``/``yaw`` (degrees) for a free-flyer, ``weight``/``acceleration`` when not zero,
    ``swing_height`` (m) when finite, so a compass gait's posture is empty (its spec and library
    key stay the study's)."""
    given = overrides if isinstance(overrides, Posture) else check_posture(overrides or {}, "")
    own = robot.description.posture
    if own.height is not None:
        _check_own_height(robot)
    many = joint_count(robot) > COMPASS_JOINTS
    defaults = {
        "tilt": DEFAULT_TILT,
        "yaw": DEFAULT_YAW,
        "weight": DEFAULT_WEIGHT if many else 0.0,
        "acceleration": (_acceleration_default(cost) if many else 0.0),
        "swing_height": (default_swing_height(robot) if many else math.inf),
    }
    out = {}
    for key, default in defaults.items():
        value = getattr(given, key)
        value = getattr(own, key) if value is None else value
        out[key] = float(default if value is None else value)
    if free_flyer(robot) is None:
        for key in ("tilt", "yaw"):
            if getattr(given, key) is not None:
                raise inputs.InputError(f"{key}: robot {robot.name!r} {_no_rotation(robot, key)}")
            del out[key]
    if not math.isfinite(out["swing_height"]):
        del out["swing_height"]
    return {k: v for k, v in out.items() if k in ("tilt", "yaw") or v}


def problem_options(posture: dict[str, Any] | None) -> dict[str, bool | None]:
    """The :class:`~gaitopt.problem.formulation.GaitProblem` options a requested ``posture`` needs:
    ``posture_terms`` and ``swing_ceiling`` True where it asks for a posture or acceleration
    weight or a finite swing height, else None (the robot's default). Why: both are structure
    (rows and terms of the NLP), built once; their values are per solve."""
    posture = posture or {}
    height = posture.get("swing_height")
    ceiling = height is not None and math.isfinite(float(height))
    return {
        "posture_terms": True if posture.get("weight") or posture.get("acceleration") else None,
        "swing_ceiling": True if ceiling else None,
    }


def default_swing_height(robot) -> float:
    """:data:`SWING_HEIGHT_SHARE` of the leg length (m), rounded to the millimetre (a spec's and
    a library key's value reads as a number a user would write)."""
    from gaitopt.model.robot import leg_length

    return round(SWING_HEIGHT_SHARE * leg_length(robot), 3)


def _no_rotation(robot, key: str) -> str:
    """Why ``key`` (tilt, yaw) does not apply, and what bounds the base instead: its own
    rotation coordinates (a planar base's pitch), if it has any."""
    turns = [n for n in ("base_pitch", "base_roll", "base_yaw") if n in robot.coordinate_names]
    if not turns:
        return f"has no free-flyer base to {key}, and its base does not rotate"
    return (
        f"has no free-flyer base to {key}; bound its base rotation instead "
        f"(--position-bound {turns[0]}=MIN,MAX)"
    )


def _acceleration_default(cost: dict[str, float] | None) -> float:
    """:data:`DEFAULT_ACCELERATION` for a cost with ``effort`` in it (or none given), else
    :data:`TORQUE_FREE_ACCELERATION`."""
    if cost is None or cost.get("effort", 0.0):
        return DEFAULT_ACCELERATION
    return TORQUE_FREE_ACCELERATION


def rotation_entries(q, base: int):
    """(R[2,2], R[0,0], R[1,0]) of the base quaternion (x, y, z, w) at ``q[base+3 : base+7]``:
    the vertical component of the base's z axis and the horizontal components of its x axis.
    Numbers or CasADi expressions."""
    x, y, z, w = (q[base + 3 + i] for i in range(4))
    return 1 - 2 * (x * x + y * y), 1 - 2 * (y * y + z * z), 2 * (x * y + z * w)


def tilt_rows(q, base: int):
    """The tilt row ``R[2, 2]`` (bounded below by cos(tilt))."""
    return rotation_entries(q, base)[0]


def heading_rows(q, base: int, yaw: float | ca.SX):
    """Two rows >= 0 iff the base's heading is within ±``yaw`` (rad) of the walking direction:
    ``sin(yaw) R00 ∓ cos(yaw) R10`` (they also hold the x axis forward, R00 > 0)."""
    _, r00, r10 = rotation_entries(q, base)
    s, c = ca.sin(yaw), ca.cos(yaw)
    return ca.vertcat(s * r00 - c * r10, s * r00 + c * r10)


def angles(robot, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The base's tilt and heading (rad) at each configuration (rows of ``qs``): what the bounds
    hold, measured with numeric Pinocchio's rotation matrices."""
    base = free_flyer(robot)
    if base is None:
        zeros = np.zeros(len(qs))
        return zeros, zeros
    tilt, heading = [], []
    for q in np.asarray(qs, dtype=float):
        R = pin.Quaternion(q[base + 6], *q[base + 3 : base + 6]).normalized().matrix()
        tilt.append(math.acos(float(np.clip(R[2, 2], -1.0, 1.0))))
        heading.append(math.atan2(R[1, 0], R[0, 0]))
    return np.array(tilt), np.array(heading)


def scales(robot) -> tuple[float, float]:
    """(m g ℓ, m ℓ²): the torque and inertia scales the two terms are normalised by."""
    from gaitopt.model.robot import leg_length

    mass = robot.total_mass
    g = float(np.linalg.norm(robot.model.gravity.linear))
    ell = leg_length(robot)
    return mass * g * ell, mass * ell * ell


def nominal_coordinates(robot) -> np.ndarray:
    """The nominal value of each velocity coordinate's configuration (0 unless ``[nominal]``)."""
    values = np.zeros(robot.nv)
    for name, value in robot.description.nominal.items():
        values[robot.index(name)] = value
    return values


def distance(robot, q) -> ca.SX:
    """The posture term's integrand, (m g ℓ)² × the squared distance of ``q`` to the nominal
    pose: every joint from its nominal value, and the base's orientation from upright and
    forward (a free-flyer's |2 vec(quaternion)|², about its rotation angle squared; a planar
    base's pitch). The base's position is free: it walks."""
    torque, _ = scales(robot)
    nominal = nominal_coordinates(robot)
    total = 0
    base = free_flyer(robot)
    if base is not None:
        total += 4 * ca.sumsqr(q[base + 3 : base + 6])
    for i, name in enumerate(robot.coordinate_names):
        if name in _BASE_TRANSLATIONS or name.startswith("base_w"):
            continue
        total += (q[robot.config_index(name)] - nominal[i]) ** 2
    return torque**2 * total


def acceleration(robot, a) -> ca.SX:
    """The acceleration term's integrand: (m ℓ²)² × |a|², a base translation's acceleration
    divided by ℓ (so every coordinate's is an angular one)."""
    from gaitopt.model.robot import leg_length

    _, inertia = scales(robot)
    ell = leg_length(robot)
    weights = np.array(
        [1.0 / ell**2 if n in _BASE_TRANSLATIONS else 1.0 for n in robot.coordinate_names]
    )
    return inertia**2 * ca.dot(ca.DM(weights), a**2)


def nominal_height(robot) -> float:
    """The base's height above the stance foot in the nominal pose (``[nominal]`` joints, the
    base upright): what a height bound must admit."""
    q = pin.neutral(robot.model)
    for name, value in robot.description.nominal.items():
        q[robot.config_index(name)] = value
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    foot = data.oMf[robot.model.getFrameId(robot.description.feet[0])].translation
    return float(q[robot.config_index("base_z")] - foot[2])


def check_height(robot, height: tuple[float, float], name: str) -> tuple[float, float]:
    """A base height bound (MIN, MAX), refused (one line naming ``name``) if the robot has no
    base height or the bound excludes the nominal pose's."""
    lo, hi = inputs.pair(height, name)
    if "base_z" not in robot.coordinate_names:
        raise inputs.InputError(f"{name}: robot {robot.name!r} has no base height (base_z)")
    nominal = nominal_height(robot)
    if not lo <= nominal <= hi:
        raise inputs.InputError(
            f"{name} [{lo:g}, {hi:g}] m excludes the nominal pose's base height {nominal:.3g} m; "
            "widen it (or change [nominal])"
        )
    return lo, hi


def _check_own_height(robot) -> None:
    """``[posture] height`` is base_z's bounds, given once, and admits the nominal pose."""
    from gaitopt.model.errors import RobotError

    if "base_z" in robot.description.bounds.position:
        raise RobotError(
            f"robot {robot.name!r}: posture.height and bounds.position.base_z both bound the "
            "base height; give one"
        )
    try:
        check_height(
            robot, robot.description.posture.height, f"robot {robot.name!r}: posture.height"
        )
    except inputs.InputError as exc:
        raise RobotError(str(exc)) from None
