"""Synthetic gaits whose geometry is known in closed form, for testing the views without a solver.

``compass_gait``: the compass biped with its stance foot (foot_a) pinned at the origin, the stance
leg swinging from -0.25 to 0.25 rad and the swing leg mirroring it, θ_a(t) = -θ_max cos(π t / T),
θ_b = -θ_a. The hip is where a pinned foot puts it, hip = r (sin θ_a, cos θ_a); the swing foot lands
at hip - r (sin θ_b, cos θ_b) = 2 r sin θ_max = the step length. Velocities and accelerations are
the exact derivatives; the stance foot carries the weight of both legs (λ = [0, 2 m g]).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gaitopt.model.robot import load_robot
from gaitopt.results.gait import Gait, GaitSpec

G = 9.81
THETA_MAX = 0.25
STEP_TIME = 0.6


def compass_angles(t: np.ndarray, T: float = STEP_TIME, theta_max: float = THETA_MAX):
    """(θ_a, θ̇_a, θ̈_a) at times ``t``; θ_b = -θ_a."""
    w = np.pi / T
    return (
        -theta_max * np.cos(w * t),
        theta_max * w * np.sin(w * t),
        theta_max * w**2 * np.cos(w * t),
    )


def compass_feet(t: np.ndarray, r: float = 1.0, T: float = STEP_TIME):
    """Closed-form world (x, z) of hip, foot_a and foot_b at ``t`` (each N × 2)."""
    th, _, _ = compass_angles(np.asarray(t, dtype=float), T)
    hip = np.column_stack([r * np.sin(th), r * np.cos(th)])
    foot_a = hip - r * np.column_stack([np.sin(th), np.cos(th)])
    foot_b = hip - r * np.column_stack([np.sin(-th), np.cos(-th)])
    return hip, foot_a, foot_b


def compass_gait(points: int = 31, leg_length: float = 1.0, leg_mass: float = 5.0) -> Gait:
    """The stance-pinned compass step described in the module docstring."""
    robot = load_robot("compass", leg_length=leg_length, leg_mass=leg_mass)
    r, T = leg_length, STEP_TIME
    t = np.linspace(0.0, T, points)
    th, dth, ddth = compass_angles(t, T)
    q = np.column_stack([r * np.sin(th), r * np.cos(th), th, -th])
    v = np.column_stack([r * np.cos(th) * dth, -r * np.sin(th) * dth, dth, -dth])
    a = np.column_stack(
        [
            r * (np.cos(th) * ddth - np.sin(th) * dth**2),
            -r * (np.sin(th) * ddth + np.cos(th) * dth**2),
            ddth,
            -ddth,
        ]
    )
    lam = np.tile([0.0, 2 * leg_mass * G], (points, 1))
    spec = GaitSpec(
        robot="compass",
        robot_parameters={"leg_length": leg_length, "leg_mass": leg_mass},
        step_length=2 * r * np.sin(THETA_MAX),
        torque_limit=50.0,
        friction=0.7,
        step_time=(0.2, 3.0),
    )
    return dataclasses.replace(
        posed_gait(robot, spec, t, q),
        v=v,
        a=a,
        lam=lam,
        v_plus=0.8 * (robot.symmetry.T @ v[-1]),
        impulse=np.array([0.0, 2 * leg_mass * 0.3]),
    )


def posed_gait(robot, spec: GaitSpec, times: np.ndarray, q: np.ndarray) -> Gait:
    """A gait that only takes the poses ``q`` at ``times``: zero velocities, torques and forces
    (for facts read off configurations alone: tilt, file round trips)."""
    points, nv = len(times), robot.nv
    return Gait(
        spec=spec,
        times=np.asarray(times, dtype=float),
        q=np.asarray(q, dtype=float),
        v=np.zeros((points, nv)),
        a=np.zeros((points, nv)),
        u=np.zeros((points, robot.nu)),
        lam=np.zeros((points, robot.ncontact)),
        v_plus=np.zeros(nv),
        impulse=np.zeros(robot.ncontact),
        success=True,
        status="synthetic",
        cost=0.0,
        iterations=0,
        solve_seconds=0.0,
        coordinate_names=list(robot.coordinate_names),
    )


def tilted_gait(robot, roll_max: float, yaw_rate: float, points: int = 21) -> Gait:
    """A free-flyer standing still on its neutral joints, its base 1 m up and rolled by
    roll_max sin(πt/T) about its x axis after a yaw of yaw_rate t: its tilt from upright is the
    roll, whatever the yaw (largest at t = T/2, a point)."""
    import pinocchio as pin

    t = np.linspace(0.0, STEP_TIME, points)
    q = np.tile(pin.neutral(robot.model), (points, 1))
    q[:, 2] = 1.0
    for k, tk in enumerate(t):
        yaw = pin.rpy.rpyToMatrix(0.0, 0.0, yaw_rate * tk)
        roll = pin.rpy.rpyToMatrix(roll_max * np.sin(np.pi * tk / STEP_TIME), 0.0, 0.0)
        q[k, 3:7] = pin.Quaternion(yaw @ roll).coeffs()
    spec = GaitSpec(robot=robot.name, robot_parameters=dict(robot.parameters), step_length=0.3)
    return posed_gait(robot, spec, t, q)
