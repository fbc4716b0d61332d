"""What a movement analyst reads off one gait: timing, swing-foot path, effort, contact and impact.

Every metric is a plain float, computed from a :class:`~gaitopt.results.gait.Gait` and its
:class:`~gaitopt.model.robot.Robot` with numeric Pinocchio (never the symbolic dynamics, so that scoring a
library of thousands of gaits needs no CasADi). The swing foot is ``description.feet[1]``, the stance
foot ``feet[0]``, the hip ``description.hip_frame``; world x is forward, z up, the ground is z = 0.

Where a metric depends on the motion *between* the transcription's points, it is evaluated on a
dense resampling: each interval between consecutive points is cut into ``dense`` equal pieces, v and
u are interpolated linearly, and q by the cubic Hermite curve through (q, v) at both ends when the
configuration space is a vector space (nq == nv: the planar and Euler-angle roots, 1-dof joints),
else linearly on the configuration manifold (``pin.interpolate``). Why Hermite for q: a straight
chord between two points of a rotating leg cuts inside the arc (by ~r Δθ²/8), which would show a
foot that only touches the ground as dipping below it; the Hermite curve uses the velocities the
transcription already has, needs no knowledge of the collocation scheme, and errs by O(Δt⁴).

Definitions (T = step time, L = the spec's step length, P points t_0 .. t_{P-1}):

``step_time``
    T = t_{P-1} - t_0 (s).
``speed``
    L / T (m/s).
``cadence``
    60 / T, steps per minute.
``swing_peak_height``
    max over the dense step of the swing foot's z (m); the lift-off height if it never rises.
``swing_time_below_ground``
    time the swing foot spends at z < 0 (s): z is taken as piecewise linear between the dense
    samples and the zero crossings are solved exactly. The compass's foot passes through the
    ground plane (the study assumes it swings out of plane), so this is often > 0 there.
``swing_excursion``
    max over the dense step of (swing-foot x - landing x), clipped at 0 (m), where landing x is the
    swing foot's x at the last point (the impact): how far the leg swings past where it lands and
    comes back.
``swing_reversals``
    number of sign changes of the swing-leg angle's rate over the points (the study's "stagger":
    several swings before the step). The angle is atan2(hip_x - foot_x, hip_z - foot_z) from the
    frames, so it is defined for any robot; its rate comes from the frames' velocities at each
    point (no finite differences). Rates below 1e-3 of the largest |rate| are treated as zero so
    that a leg at rest, or a zero landing exactly on a point, does not count as extra reversals.
``peak_torque``
    max |u| over the points and actuators (N m); linear interpolation peaks at points anyway.
``rms_torque``
    sqrt( (1 / (T n_u)) ∫ Σ_k u_k² dt ), trapezoidal integration over the points: the RMS over time
    and actuators, so a constant torque c on every actuator gives exactly |c|.
``cost_of_transport``
    ∫ Σ_k |u_k q̇_k| dt / (m g L), with q̇ = Bᵀv the actuated coordinates' velocities, m the model's
    total mass and g = |gravity|. The absolute value is taken per actuator (negative work is not
    recovered, nor does one joint's braking cancel another's driving); for one actuator this is
    ∫|u·q̇| dt. The power changes sign between points, so it is integrated on the dense resampling.
``peak_normal_force``
    max of the stance foot's normal (z) reaction force over the points (N).
``peak_friction_usage``
    max |F_T| / F_N over the points with F_N > 0 (|F_T| the norm of the tangential components): the
    friction coefficient this gait needs. Between points a ratio of linear functions is monotone,
    so the points suffice. NaN if the foot never pushes.
``impact_loss``
    kinetic energy lost at impact (J): ½ v⁻ᵀ M v⁻ - ½ v⁺ᵀ M v⁺ with v⁻ = v at the last point,
    v⁺ = ``gait.v_plus`` and M = M(q at the last point) from ``pin.crba``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - types only; keeps this module import light
    from gaitopt.model.robot import Robot
    from gaitopt.results.gait import Gait

#: The metrics' names, in a stable order (the gait library stores one column per name).
METRICS: tuple[str, ...] = (
    "step_time",
    "speed",
    "cadence",
    "swing_peak_height",
    "swing_time_below_ground",
    "swing_excursion",
    "swing_reversals",
    "peak_torque",
    "rms_torque",
    "cost_of_transport",
    "peak_normal_force",
    "peak_friction_usage",
    "impact_loss",
)

#: Dense samples per interval between consecutive points.
DENSE = 20
#: A swing-angle rate this small, relative to the largest, counts as zero for reversals.
REVERSAL_TOLERANCE = 1e-3


def gait_metrics(gait: Gait, robot: Robot | str, dense: int = DENSE) -> dict[str, float]:
    """All metrics of ``gait`` (see the module docstring for each definition), keyed by name."""
    if isinstance(robot, str):
        from gaitopt.model.robot import load_robot

        robot = load_robot(robot, **gait.spec.robot_parameters)
    t = np.asarray(gait.times, dtype=float)
    step_time = float(t[-1] - t[0])
    out = {
        "step_time": step_time,
        "speed": _ratio(gait.spec.step_length, step_time),
        "cadence": _ratio(60.0, step_time),
    }
    out.update(_swing_metrics(gait, robot, dense))
    out.update(_torque_metrics(gait, robot, dense))
    out.update(_contact_metrics(gait, robot))
    out["impact_loss"] = kinetic_energy(robot, gait.q[-1], gait.v[-1]) - kinetic_energy(
        robot, gait.q[-1], gait.v_plus
    )
    return {name: float(out[name]) for name in METRICS}


# --- resampling ------------------------------------------------------------------------------
def dense_times(times: np.ndarray, dense: int = DENSE) -> np.ndarray:
    """The points' times with ``dense - 1`` equally spaced times inserted in every interval."""
    times = np.asarray(times, dtype=float)
    s = np.linspace(0.0, 1.0, dense, endpoint=False)
    inner = times[:-1, None] + s[None, :] * np.diff(times)[:, None]
    return np.append(inner.ravel(), times[-1])


def resample_q(
    robot: Robot, times: np.ndarray, q: np.ndarray, t: np.ndarray, v: np.ndarray | None = None
) -> np.ndarray:
    """q at times ``t``: cubic Hermite through (q, v) if given and nq == nv, else linear on the
    configuration manifold (see the module docstring for why)."""
    import pinocchio as pin

    times, q = np.asarray(times, dtype=float), np.asarray(q, dtype=float)
    idx = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    span = times[idx + 1] - times[idx]
    s = np.divide(t - times[idx], span, out=np.zeros_like(t), where=span > 0)
    if v is not None and robot.nq == robot.nv:
        v = np.asarray(v, dtype=float)
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        return (
            h00[:, None] * q[idx]
            + (h10 * span)[:, None] * v[idx]
            + h01[:, None] * q[idx + 1]
            + (h11 * span)[:, None] * v[idx + 1]
        )
    return np.array(
        [
            pin.interpolate(robot.model, q[i], q[i + 1], float(f))
            for i, f in zip(idx, s, strict=True)
        ]
    )


def resample_linear(times: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Columns of ``values`` (P × n) interpolated linearly at times ``t``."""
    values = np.asarray(values, dtype=float).reshape(len(times), -1)
    return np.column_stack([np.interp(t, times, values[:, k]) for k in range(values.shape[1])])


# --- kinematics ------------------------------------------------------------------------------
def frame_positions(robot: Robot, q: np.ndarray, frames: list[str]) -> np.ndarray:
    """World positions (N × len(frames) × 3) of named frames along configurations q (N × nq)."""
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    ids = [model.getFrameId(name) for name in frames]
    out = np.empty((len(q), len(frames), 3))
    for n, qn in enumerate(q):
        pin.framesForwardKinematics(model, data, qn)
        for k, fid in enumerate(ids):
            out[n, k] = data.oMf[fid].translation
    return out


def frame_velocities(
    robot: Robot, q: np.ndarray, v: np.ndarray, frames: list[str]
) -> tuple[np.ndarray, np.ndarray]:
    """World positions and linear velocities (both N × len(frames) × 3) of named frames."""
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    ids = [model.getFrameId(name) for name in frames]
    pos = np.empty((len(q), len(frames), 3))
    vel = np.empty_like(pos)
    for n, (qn, vn) in enumerate(zip(q, v, strict=True)):
        pin.forwardKinematics(model, data, qn, vn)
        pin.updateFramePlacements(model, data)
        for k, fid in enumerate(ids):
            pos[n, k] = data.oMf[fid].translation
            vel[n, k] = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
    return pos, vel


def kinetic_energy(robot: Robot, q: np.ndarray, v: np.ndarray) -> float:
    """½ vᵀ M(q) v with M from ``pin.crba`` (symmetrised: crba may fill only the upper triangle)."""
    import pinocchio as pin

    model = robot.model
    mass = pin.crba(model, model.createData(), np.asarray(q, dtype=float))
    mass = np.triu(mass) + np.triu(mass, 1).T
    v = np.asarray(v, dtype=float)
    return 0.5 * float(v @ mass @ v)


def swing_angle_rate(hip: np.ndarray, foot: np.ndarray, hip_v: np.ndarray, foot_v: np.ndarray):
    """d/dt atan2(hip_x - foot_x, hip_z - foot_z), from positions and velocities (N × 3)."""
    dx, dz = (hip - foot)[:, 0], (hip - foot)[:, 2]
    ddx, ddz = (hip_v - foot_v)[:, 0], (hip_v - foot_v)[:, 2]
    return (dz * ddx - dx * ddz) / (dx * dx + dz * dz)


# --- scalar helpers --------------------------------------------------------------------------
def time_below(t: np.ndarray, z: np.ndarray) -> float:
    """Time with z < 0, z piecewise linear between samples (crossings solved exactly)."""
    t, z = np.asarray(t, dtype=float), np.asarray(z, dtype=float)
    z0, z1, dt = z[:-1], z[1:], np.diff(t)
    both = (z0 < 0) & (z1 < 0)
    cross = (z0 < 0) != (z1 < 0)
    neg = np.where(z0 < 0, -z0, -z1)  # the negative end's depth, for crossing segments
    frac = np.divide(neg, np.abs(z1 - z0), out=np.zeros_like(z0), where=cross)
    return float(dt[both].sum() + (dt * frac)[cross].sum())


def count_reversals(rate: np.ndarray, tolerance: float = REVERSAL_TOLERANCE) -> int:
    """Sign changes of ``rate``, ignoring values below ``tolerance`` × max |rate|."""
    rate = np.asarray(rate, dtype=float)
    scale = np.max(np.abs(rate)) if rate.size else 0.0
    if not np.isfinite(scale) or scale == 0.0:
        return 0
    signs = np.sign(rate[np.abs(rate) > tolerance * scale])
    return int(np.count_nonzero(signs[1:] != signs[:-1]))


def _ratio(a: float, b: float) -> float:
    return float(a) / float(b) if b > 0 else float("nan")


# --- metric groups ---------------------------------------------------------------------------
def _swing_metrics(gait: Gait, robot: Robot, dense: int) -> dict[str, float]:
    """Swing-foot height, time below ground, excursion past landing, and leg reversals."""
    d = robot.description
    swing, hip = d.feet[1], d.hip_frame
    t = dense_times(gait.times, dense)
    q = resample_q(robot, gait.times, gait.q, t, gait.v)
    foot = frame_positions(robot, q, [swing])[:, 0]
    pos, vel = frame_velocities(robot, gait.q, gait.v, [getattr(robot, "swing_hip", hip), swing])
    rate = swing_angle_rate(pos[:, 0], pos[:, 1], vel[:, 0], vel[:, 1])
    landing_x = pos[-1, 1, 0]
    return {
        "swing_peak_height": float(foot[:, 2].max()),
        "swing_time_below_ground": time_below(t, foot[:, 2]),
        "swing_excursion": max(0.0, float((foot[:, 0] - landing_x).max())),
        "swing_reversals": float(count_reversals(rate)),
    }


def _torque_metrics(gait: Gait, robot: Robot, dense: int) -> dict[str, float]:
    """Peak and RMS torque over the points; cost of transport on the dense resampling."""
    import pinocchio as pin

    times = np.asarray(gait.times, dtype=float)
    u = np.asarray(gait.u, dtype=float).reshape(len(times), -1)
    step_time = times[-1] - times[0]
    rms = np.sqrt(np.trapezoid((u**2).sum(axis=1), times) / (step_time * u.shape[1]))
    t = dense_times(times, dense)
    qdot = resample_linear(times, np.asarray(gait.v) @ robot.actuation, t)
    power = np.abs(resample_linear(times, u, t) * qdot).sum(axis=1)
    weight = pin.computeTotalMass(robot.model) * np.linalg.norm(robot.model.gravity.linear)
    return {
        "peak_torque": float(np.abs(u).max()) if u.size else 0.0,
        "rms_torque": float(rms) if u.size else 0.0,
        "cost_of_transport": _ratio(np.trapezoid(power, t), weight * gait.spec.step_length),
    }


def _contact_metrics(gait: Gait, robot: Robot) -> dict[str, float]:
    """Peak normal force and the friction coefficient the stance foot needs."""
    lam = np.asarray(gait.lam, dtype=float).reshape(len(gait.times), -1)
    axes = robot.contact_axes
    normal = lam[:, axes.index(2)]
    tangential = np.linalg.norm(lam[:, [i for i, a in enumerate(axes) if a != 2]], axis=1)
    pushing = normal > 0
    usage = (tangential[pushing] / normal[pushing]).max() if pushing.any() else float("nan")
    return {"peak_normal_force": float(normal.max()), "peak_friction_usage": float(usage)}


def lateral_sway(gait: Gait, robot: Robot) -> float:
    """Peak-to-peak sideways (world y) travel of the hip frame over the step (m).

    Not in :data:`METRICS` (library columns) because planar robots have no lateral axis: a 3D
    gait shifts its weight over the stance foot, which the planar model cannot show."""
    hip = frame_positions(robot, np.asarray(gait.q), [robot.description.hip_frame])
    return float(np.ptp(hip[:, 0, 1]))
