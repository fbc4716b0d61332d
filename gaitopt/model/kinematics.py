"""Stance/swing foot and hip kinematics of a robot, as CasADi expressions.

What the gait problem, its costs, the guess and the CVODES verification all need to know about the
feet: positions, contact Jacobian rows along the contact axes, drifts, and the swing leg's angle.
All of it comes from the robot's description (which frames are the feet and the hip) and its
symbolic dynamics; nothing here is specific to one robot.
"""

from __future__ import annotations

import casadi as ca


class Kinematics:
    """Stance/swing foot and hip quantities of a robot, from its symbolic dynamics."""

    def __init__(self, robot) -> None:
        dyn = robot.dynamics
        stance, swing = robot.description.feet
        self.axes = list(robot.contact_axes)
        self._placement = {
            n: dyn.frame_placement(n) for n in (stance, swing, robot.description.hip_frame)
        }
        self._jacobian = {
            n: dyn.frame_jacobian(n) for n in (stance, swing, robot.description.hip_frame)
        }
        self._drift = {n: dyn.frame_drift(n) for n in (stance, swing)}
        self.stance, self.swing, self.hip = stance, swing, robot.description.hip_frame

    def position(self, frame: str, q) -> ca.SX:
        return self._placement[frame](q)[0]

    def contact_jacobian(self, frame: str, q) -> ca.SX:
        """Rows of the world-aligned linear Jacobian along the contact axes."""
        return self._jacobian[frame](q)[self.axes, :]

    def contact_drift(self, frame: str, q, v) -> ca.SX:
        return self._drift[frame](q, v)[self.axes]

    def velocity(self, frame: str, q, v) -> ca.SX:
        return self._jacobian[frame](q)[:3, :] @ v

    def swing_leg(self, q, v) -> tuple[ca.SX, ca.SX]:
        """The swing leg's angle from the vertical in the sagittal plane, and its rate."""
        d = self.position(self.hip, q) - self.position(self.swing, q)
        dd = self.velocity(self.hip, q, v) - self.velocity(self.swing, q, v)
        angle = ca.atan2(d[0], d[2])
        rate = (d[2] * dd[0] - d[0] * dd[2]) / (d[0] ** 2 + d[2] ** 2)
        return angle, rate
