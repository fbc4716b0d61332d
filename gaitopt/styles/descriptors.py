"""Style descriptors: how a gait looks, as numbers that compare across robots and speeds.

Every descriptor is computed from a gait's trajectory with numeric Pinocchio through the robot
description's swing foot (``feet[1]``), hip frame and actuators, so it is defined for any robot;
and it is normalised by the robot's leg length ℓ (hip to foot along the chain,
:func:`gaitopt.model.robot.leg_length`), its weight m g, and the step time T, so that gaits of
different robots and speeds compare. Quantities :mod:`gaitopt.results.metrics` already defines (swing-foot
peak height, excursion past the landing point, reversals, time below ground) are reused from
there, never defined twice: a descriptor is at most that metric divided by a scale.

The swing-leg angle θ is the virtual leg's angle from the vertical, atan2(hip_x - foot_x,
hip_z - foot_z) from the swing leg's hip (:attr:`gaitopt.model.robot.Robot.swing_hip`: the hip
frame for planar robots, the swing leg's first joint for 3D ones), the study's q_sw for the
compass. (The swing-angle costs use the fore-aft form asin(dx / ℓ), equal for a leg of constant
length; a descriptor of how a gait looks keeps the lifted foot's angle.) θ at the gait's points is interpolated by a
quintic spline (SciPy ``make_interp_spline``) for its acceleration and jerk; positions between the
points come from metrics' Hermite resampling (``dense`` samples per interval).

Definitions (phase s = t / T; T_p = 2 sqrt(ℓ / g), the legs' pendulum time):

phrasing
    ``tempo`` T / T_p (above 1: slower than a pendulum's swing) · ``froude`` speed / sqrt(g ℓ) ·
    ``first_reversal_phase`` the phase of the swing leg's first change of direction (1 if it never
    reverses; the number of reversals is the metric ``swing_reversals``) · ``pause_fraction`` the
    fraction of the step in which |θ̇| is below 10 % of its peak (the leg nearly stops) ·
    ``accel_peak_phase`` the phase where |θ̈| peaks · ``torque_peak_phase`` the phase where the
    torque norm ‖u‖ peaks (emphasis) · ``swings`` the number of forward strokes of the swing foot
    along the step (its horizontal position projected on the line from where it lifts off to
    where it lands; a change of direction counts once the foot has gone back ``SWING_BACK`` ℓ
    and ``SWING_SHARE`` of the foot's whole range, so neither a tremor nor a small wiggle before
    one big swing is a swing): 1 for a plain step (and for one swing past the landing point and
    back), 3 or more for several swings before the step.
shape
    ``swing_range`` max θ - min θ (rad) · ``lift`` swing-foot peak height / ℓ ·
    ``ground_fraction`` the fraction of the step the swing foot is within ``NEAR_GROUND`` ℓ of the
    ground or below it · ``excursion`` swing excursion past the landing point / ℓ · ``step_ratio`` step
    length / ℓ · ``hip_variation`` (max - min hip height) / ℓ · ``sway`` the hip's side-to-side
    travel (max - min of world y) / ℓ, NaN for a planar robot (it has no side to sway to).
Laban Effort proxies
    Weight ``strength`` = ½ (max|u| / (m g ℓ) + max λ_N / (m g)) (strong high, light low) ·
    Time ``suddenness`` = RMS(θ̈) T_p² / swing_range over the step (π²/(2√2 tempo²) for a
    half-cosine swing; the pendulum time, not the step's, so that a slow step with gentle
    accelerations is sustained; sudden high) ·
    Flow ``smoothness`` = the log dimensionless jerk of θ, -ln(T⁵ / swing_range² ∫ θ⃛² dt)
    (-ln(π⁶/8) ≈ -4.79 for a half-cosine; free flow high, bound low) · Space ``directness`` =
    |foot(T) - foot(0)| / the swing foot's path length (1 for a straight path; direct high).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.interpolate import make_interp_spline

from gaitopt.results import metrics

if TYPE_CHECKING:  # pragma: no cover
    from gaitopt.model.robot import Robot
    from gaitopt.results.gait import Gait

#: The descriptors' names, in a stable order (the gait library stores one column per name).
DESCRIPTORS: tuple[str, ...] = (
    "tempo",
    "froude",
    "first_reversal_phase",
    "pause_fraction",
    "accel_peak_phase",
    "torque_peak_phase",
    "swing_range",
    "lift",
    "ground_fraction",
    "excursion",
    "step_ratio",
    "hip_variation",
    "strength",
    "suddenness",
    "smoothness",
    "directness",
    "swings",
    "sway",
)
#: Descriptors that are NaN where the robot has no such motion (a planar robot cannot sway): a
#: stored NaN of these is the value, not a missing column (readers do not recompute for it).
UNDEFINED_OK: tuple[str, ...] = ("sway",)
#: Metrics that style rules read next to the descriptors (one definition, in gaitopt.results.metrics).
STYLE_METRICS: tuple[str, ...] = ("swing_reversals",)
#: "Within a few cm of the ground": this fraction of the leg length (5 cm for a 1 m leg).
NEAR_GROUND = 0.05
#: |θ̇| below this fraction of its peak is a pause.
PAUSE = 0.1
#: The swing foot changes direction once it has gone back this fraction of the leg length...
SWING_BACK = 0.05
#: ... and this fraction of its whole range along the step.
SWING_SHARE = 0.25


class DescriptorError(ValueError):
    """A gait whose robot lacks what a descriptor needs; the message names it."""


def scales(robot: Robot) -> dict[str, float]:
    """The normalising scales of ``robot``: leg length ℓ (m), g (m/s²), weight m g (N)."""
    import pinocchio as pin

    from gaitopt.model.robot import leg_length

    g = float(np.linalg.norm(robot.model.gravity.linear))
    length = leg_length(robot)
    if not length > 0:
        raise DescriptorError(
            f"robot {robot.name!r}: its hip frame and swing foot coincide (leg length 0); "
            "descriptors are normalised by the leg length"
        )
    return {"leg_length": length, "g": g, "weight": pin.computeTotalMass(robot.model) * g}


def check_frames(robot: Robot) -> None:
    """Fail clearly if the model lacks the frames the descriptors read."""
    d = robot.description
    for role, frame in (("swing foot", d.feet[1]), ("hip", d.hip_frame)):
        if not robot.model.existFrame(frame):
            raise DescriptorError(
                f"robot {robot.name!r} has no frame {frame!r} (its {role}); style descriptors "
                "need the feet and hip frames named in its robot.toml"
            )


def gait_descriptors(gait: Gait, robot: Robot, dense: int = metrics.DENSE) -> dict[str, float]:
    """All descriptors of ``gait`` (see the module docstring), keyed by name."""
    check_frames(robot)
    s = scales(robot)
    ell, g = s["leg_length"], s["g"]
    d = robot.description
    times = np.asarray(gait.times, dtype=float)
    T = float(times[-1] - times[0])
    if not T > 0:
        raise DescriptorError(f"gait of {robot.name!r} has a step time of {T} s")
    phase = (times - times[0]) / T

    t = metrics.dense_times(times, dense)
    q = metrics.resample_q(robot, times, gait.q, t, gait.v)
    swing_hip = getattr(robot, "swing_hip", d.hip_frame)  # the swing leg's angle's origin
    dense_pos = metrics.frame_positions(robot, q, [d.hip_frame, d.feet[1], swing_hip])
    hip, foot = dense_pos[:, 0], dense_pos[:, 1]
    theta_dense = _angle(dense_pos[:, 2], foot)

    pos, vel = metrics.frame_velocities(robot, gait.q, gait.v, [swing_hip, d.feet[1]])
    rate = metrics.swing_angle_rate(pos[:, 0], pos[:, 1], vel[:, 0], vel[:, 1])
    theta = _angle(pos[:, 0], pos[:, 1])
    distinct = np.concatenate([[True], np.diff(times) > 0])  # a repeated time is one sample
    spline = make_interp_spline(times[distinct], theta[distinct], k=min(5, int(distinct.sum()) - 1))
    accel, jerk = spline.derivative(2)(t), spline.derivative(3)(t)
    span = float(np.ptp(theta_dense))
    dense_rate = spline.derivative(1)(t)
    peak_rate = float(np.abs(dense_rate).max())

    u = np.asarray(gait.u, dtype=float).reshape(len(times), -1)
    lam = np.asarray(gait.lam, dtype=float).reshape(len(times), -1)
    normal = lam[:, list(robot.contact_axes).index(2)]
    step = np.linalg.norm(np.diff(foot, axis=0), axis=1).sum()
    out = {
        "tempo": T / (2.0 * np.sqrt(ell / g)),
        "froude": gait.spec.step_length / T / np.sqrt(g * ell),
        "first_reversal_phase": _first_reversal(phase, rate),
        "pause_fraction": metrics.time_below(t, np.abs(dense_rate) - PAUSE * peak_rate) / T,
        "accel_peak_phase": float((t[np.argmax(np.abs(accel))] - times[0]) / T),
        "torque_peak_phase": float(phase[np.argmax(np.linalg.norm(u, axis=1))]) if u.size else 0,
        "swing_range": span,
        "lift": float(foot[:, 2].max()) / ell,
        "ground_fraction": metrics.time_below(t, foot[:, 2] - NEAR_GROUND * ell) / T,
        "excursion": max(0.0, float((foot[:, 0] - foot[-1, 0]).max())) / ell,
        "step_ratio": gait.spec.step_length / ell,
        "hip_variation": float(np.ptp(hip[:, 2])) / ell,
        "strength": 0.5
        * (
            (float(np.abs(u).max()) if u.size else 0.0) / (s["weight"] * ell)
            + float(normal.max()) / s["weight"]
        ),
        "suddenness": _rms(t, accel) * 4 * ell / g / span if span > 0 else np.nan,
        "smoothness": _ldlj(t, jerk, T, span),
        "directness": float(np.linalg.norm(foot[-1] - foot[0]) / step) if step > 0 else 1.0,
        "swings": _swings(_along_step(foot), ell),
        "sway": float(np.ptp(hip[:, 1])) / ell if 1 in robot.contact_axes else np.nan,
    }
    return {name: float(out[name]) for name in DESCRIPTORS}


def _along_step(foot: np.ndarray) -> np.ndarray:
    """The foot's horizontal position along the step: projected on the line from its first to
    its last position (the walking direction, turning or not)."""
    direction = foot[-1, :2] - foot[0, :2]
    norm = np.linalg.norm(direction)
    unit = direction / norm if norm > 0 else np.array([1.0, 0.0])
    return (foot[:, :2] - foot[0, :2]) @ unit


def _swings(x: np.ndarray, ell: float) -> int:
    """Forward strokes of the foot's position ``x`` along the step (see the module docstring)."""
    return forward_strokes(x, max(SWING_BACK * ell, SWING_SHARE * float(np.ptp(x))))


def forward_strokes(x: np.ndarray, back: float) -> int:
    """How many times ``x`` moves forward (up) between changes of direction, a change counting
    only once ``x`` has gone the other way by ``back`` (hysteresis: a zigzag filter)."""
    direction, strokes = 0, 0
    high = low = float(x[0])
    for value in map(float, x[1:]):
        high, low = max(high, value), min(low, value)
        if direction <= 0 and value - low >= back:
            direction, high, strokes = 1, value, strokes + 1
        elif direction >= 0 and high - value >= back:
            direction, low = -1, value
    return strokes


def _angle(hip: np.ndarray, foot: np.ndarray) -> np.ndarray:
    """The virtual swing leg's angle from the vertical (sagittal plane)."""
    return np.arctan2(hip[:, 0] - foot[:, 0], hip[:, 2] - foot[:, 2])


def _first_reversal(phase: np.ndarray, rate: np.ndarray) -> float:
    """Phase of the first sign change of ``rate`` (ignoring near-zero rates as metrics does)."""
    scale = np.abs(rate).max() if rate.size else 0.0
    if not scale > 0:
        return 1.0
    keep = np.abs(rate) > metrics.REVERSAL_TOLERANCE * scale
    signs, where = np.sign(rate[keep]), phase[keep]
    change = np.flatnonzero(signs[1:] != signs[:-1])
    if not change.size:
        return 1.0
    i = change[0]  # the zero lies between the kept samples i and i + 1
    r0, r1 = rate[keep][i], rate[keep][i + 1]
    return float(where[i] + (where[i + 1] - where[i]) * r0 / (r0 - r1))


def _rms(t: np.ndarray, x: np.ndarray) -> float:
    return float(np.sqrt(np.trapezoid(x**2, t) / (t[-1] - t[0])))


def _ldlj(t: np.ndarray, jerk: np.ndarray, T: float, span: float) -> float:
    """Log dimensionless jerk -ln(T⁵ / span² ∫ jerk² dt) (Hogan and Sternad's LDLJ)."""
    if not span > 0:
        return np.nan
    integral = float(np.trapezoid(jerk**2, t))
    if not integral > 0:
        return np.inf
    return -float(np.log(T**5 / span**2 * integral))
