"""Is a verified gait a plausible walk? The facts that show a degenerate one at a glance.

Why beside verification: verification says a gait is a true motion of the model; it does not say
the motion is a walk anyone would want. A gait with its pelvis tipped 80°, a swing foot raised to
the hip, a stance foot that slides, or a step time pinned at its bound verifies all the same. These
numbers say so in the summary and ``--json`` (computed by the solver with every verification, from
the trajectories, with numeric Pinocchio):

``active_bounds``
    the bounds the gait sits on, in words: the step time at its lower or upper bound (within
    :data:`STEP_TIME_SHARE` of it), per joint the torque (|u| within :data:`TORQUE_SHARE`
    of its limit), position and velocity bounds (within :data:`STATE_MARGIN`, beyond the
    back-off a solve keeps its points inside its bounds), with how many of the points do, and a
    free-flyer's posture bounds (tilt, yaw; within :data:`STATE_MARGIN` rad, over the samples)
    and the swing-foot ceiling (within :data:`STATE_MARGIN` m);
``max_tilt_deg``
    the largest angle between the base's z axis and the vertical over the step (degrees); None
    for a base that cannot rotate (a planar translation, a fixed root). "Upright" is the base
    frame of the URDF at the neutral pose;
``swing_peak_height``
    the swing foot's highest point over the step (m), beside ``leg_length`` (hip to foot);
``stance_slip``
    the stance foot's largest distance from where it stood at the start, along the contact's
    axes (m): between the points the motion is the views' interpolation (Hermite on q and v, or
    geodesic on a quaternion base).

The motion between points is resampled as :mod:`gaitopt.results.metrics` does (about
:data:`SAMPLES` samples over the step).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from gaitopt.results.metrics import dense_times, resample_q

if TYPE_CHECKING:  # pragma: no cover
    from gaitopt.model.robot import Robot
    from gaitopt.results.gait import Gait

#: A step time within this share of its bound counts as on it.
STEP_TIME_SHARE = 1e-3
#: |u| at least (1 - this) of its limit counts as on the torque limit.
TORQUE_SHARE = 1e-3
#: A position or velocity within this (rad, m, rad/s, m/s) of its bound counts as on it: twice
#: the back-off a solve at the default tolerance holds its points inside their bounds (5e-4).
STATE_MARGIN = 2e-3
#: About this many samples of the step in all (at least two per interval): what the numbers are
#: read from. Why a total: the cost is numeric forward kinematics per sample, and the solver
#: computes this with every verification (about a fifth of a CVODES verification's time).
SAMPLES = 400


def plausibility(gait: Gait, robot: Robot, samples: int = SAMPLES) -> dict[str, Any]:
    """The plausibility facts of ``gait`` (see the module docstring), as plain JSON values."""
    import pinocchio as pin

    from gaitopt.model.robot import leg_length

    d = robot.description
    dense = max(2, -(-samples // max(len(gait.times) - 1, 1)))
    q = resample_q(robot, gait.times, gait.q, dense_times(gait.times, dense), gait.v)
    model = robot.model
    data = model.createData()
    ids = [model.getFrameId(name) for name in d.feet]
    feet, base = np.empty((len(q), 2, 3)), np.empty((len(q), 3, 3))
    for n, qn in enumerate(q):
        pin.framesForwardKinematics(model, data, qn)
        feet[n] = [data.oMf[i].translation for i in ids]
        base[n] = data.oMi[min(1, model.njoints - 1)].rotation
    axes = list(robot.contact_axes)
    slip = np.linalg.norm((feet[:, 0] - feet[0, 0])[:, axes], axis=1)
    rotates = d.root_joint not in ("fixed", "sagittal-translation")
    upright = np.clip(base[:, 2, 2], -1.0, 1.0)  # base z on world z
    tilt = float(np.degrees(np.arccos(upright.min()))) if rotates else None
    return {
        "active_bounds": active_bounds(gait, robot)
        + _posture_bounds(gait, base)
        + _ceiling_bound(gait, feet[:, 1, 2]),
        "max_tilt_deg": tilt,
        "swing_peak_height": float(feet[:, 1, 2].max()),
        "leg_length": float(leg_length(robot)),
        "stance_slip": float(slip.max()),
    }


def active_bounds(gait: Gait, robot: Robot) -> list[str]:
    """The bounds ``gait`` sits on, in words (see the module docstring)."""
    spec, out, points = gait.spec, [], len(gait.times)
    lo, hi = spec.step_time
    if gait.step_time <= lo * (1 + STEP_TIME_SHARE):
        out.append(f"step time at its lower bound {lo:g} s")
    if gait.step_time >= hi * (1 - STEP_TIME_SHARE):
        out.append(f"step time at its upper bound {hi:g} s")
    limits = spec.torque_limits_of(robot.description.actuated)
    for k, name in enumerate(robot.description.actuated):
        count = int(np.sum(np.abs(gait.u[:, k]) >= (1 - TORQUE_SHARE) * limits[k]))
        if count:
            out.append(f"{name} torque at its limit {limits[k]:g} N m ({count}/{points} points)")
    for name, kind, values, low, high in _state_rows(gait, robot):
        for side, bound, near in (
            ("lower", low, values <= low + STATE_MARGIN),
            ("upper", high, values >= high - STATE_MARGIN),
        ):
            count = int(np.sum(near)) if np.isfinite(bound) else 0
            if count:
                out.append(f"{name} {kind} at its {side} bound {bound:g} ({count}/{points} points)")
    return out


def _posture_bounds(gait: Gait, base: np.ndarray) -> list[str]:
    """The posture bounds (``GaitSpec.posture``'s tilt and yaw, degrees) that the base's
    rotations ``base`` (one 3x3 matrix per sample) reach, within :data:`STATE_MARGIN` rad.

    Why: a tilt pinned at its bound is a pelvis that would tip further if it could, which a
    maximum tilt alone (below the bound) does not tell."""
    posture, out = gait.spec.posture, []
    tilt = np.arccos(np.clip(base[:, 2, 2], -1.0, 1.0))
    heading = np.abs(np.arctan2(base[:, 1, 0], base[:, 0, 0]))
    for name, angle, extra in (("tilt", tilt, 0.0), ("yaw", heading, abs(gait.spec.turning))):
        if name not in posture:
            continue
        bound = np.radians(posture[name]) + extra
        near = int(np.sum(angle >= bound - STATE_MARGIN))
        if near:
            out.append(
                f"base {name} at its bound {np.degrees(bound):.3g} deg ({near}/{len(angle)} samples)"
            )
    return out


def _ceiling_bound(gait: Gait, heights: np.ndarray) -> list[str]:
    """The swing-foot ceiling (``GaitSpec.posture["swing_height"]``, m) if the swing foot's
    ``heights`` (one per sample) reach it, within :data:`STATE_MARGIN`."""
    ceiling = gait.spec.posture.get("swing_height")
    if ceiling is None:
        return []
    near = int(np.sum(heights >= ceiling - STATE_MARGIN))
    if not near:
        return []
    return [f"swing foot at its height bound {ceiling:.3g} m ({near}/{len(heights)} samples)"]


def _state_rows(gait: Gait, robot: Robot):
    """(coordinate, "position" or "velocity", values at the points, lower, upper bound) of every
    coordinate (a free-flyer's rotation has no position row)."""
    from gaitopt.model.robot import RobotError

    q_lo, q_hi = robot.position_bounds(gait.spec.position_bounds)
    v_lo, v_hi = robot.velocity_bounds(gait.spec.velocity_limit)
    for i, name in enumerate(robot.coordinate_names):
        try:
            j = robot.config_index(name)
            yield name, "position", gait.q[:, j], q_lo[j], q_hi[j]
        except RobotError:
            pass  # base_wx, base_wy, base_wz: velocity coordinates only
        yield name, "velocity", gait.v[:, i], v_lo[i], v_hi[i]
