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
        #: The swing leg's hip (:attr:`gaitopt.model.robot.Robot.swing_hip`): the hip frame for
        #: the compass, the swing leg's first joint for a 3D robot.
        self.swing_hip = robot.swing_hip
        self.swing_reach = robot.swing_reach
        self.swing_rigid = robot.swing_leg_rigid
        frames = dict.fromkeys((stance, swing, robot.description.hip_frame, self.swing_hip))
        self._placement = {n: dyn.frame_placement(n) for n in frames}
        self._jacobian = {n: dyn.frame_jacobian(n) for n in frames}
        self._drift = {n: dyn.frame_drift(n) for n in (stance, swing)}
        self.stance, self.swing, self.hip = stance, swing, robot.description.hip_frame
        self._q_rate = _configuration_rate(dyn) if robot.nq != robot.nv else None

    def position(self, frame: str, q) -> ca.SX:
        return self._placement[frame](q)[0]

    def contact_jacobian(self, frame: str, q) -> ca.SX:
        """Rows of the world-aligned linear Jacobian along the contact axes."""
        return self._jacobian[frame](q)[self.axes, :]

    def contact_drift(self, frame: str, q, v) -> ca.SX:
        return self._drift[frame](q, v)[self.axes]

    def velocity(self, frame: str, q, v) -> ca.SX:
        return self._jacobian[frame](q)[:3, :] @ v

    def configuration_rate(self, q, v) -> ca.SX:
        """q̇ under the velocity ``v`` at ``q``: ``v`` itself where q is Euclidean, else the
        rate of Pinocchio's ``integrate(q, ε v)`` at ε = 0 (a quaternion's q̇ is ½ q ⊗ ω).

        Why: the time derivative of an expression in q (e.g. the swing leg's angle rate) is
        ``∂f/∂q q̇``, and a free-flyer's q has 7 coordinates for v's 6."""
        return v if self._q_rate is None else self._q_rate(q, v)

    def swing_leg(self, q, v) -> tuple[ca.SX, ca.SX]:
        """The swing leg's angle from the vertical in the walking frame's sagittal (x-z) plane,
        and its rate, from the fore-aft offset ``dx`` of the swing leg's hip (:attr:`swing_hip`)
        from the swing foot.

        A rigid leg (:attr:`gaitopt.model.robot.Robot.swing_leg_rigid`, the compass) keeps the
        study's q_sw, ``atan2(dx, dz)``: smooth through a horizontal leg, which the swing-angle
        optimum reaches (``asin(dx / ℓ)``, equal below the horizontal, is singular there: its
        rate divides by zero and rounding gave NaN at IPOPT's trial points, 380,000 warnings in
        two minutes of the study grid). A leg with joints below its hip uses ``asin(dx / ℓ)``, ℓ
        its length (:attr:`swing_reach`). Why not ``atan2`` for such a leg: lifting its foot
        towards the hip's height turns that angle to ±90° without moving the foot forward
        (measured, swing-angle on Bolt: the toe kicked to 0.54 m, above the hip); the fore-aft
        offset is what the study's angle measures of a leg, and the foot's height is not."""
        d = self.position(self.swing_hip, q) - self.position(self.swing, q)
        dd = self.velocity(self.swing_hip, q, v) - self.velocity(self.swing, q, v)
        if self.swing_rigid:
            rate = (d[2] * dd[0] - d[0] * dd[2]) / (d[0] ** 2 + d[2] ** 2)
            return ca.atan2(d[0], d[2]), rate
        ratio = d[0] / self.swing_reach
        return ca.asin(ratio), dd[0] / (self.swing_reach * ca.sqrt(1.0 - ratio**2))


def _configuration_rate(dyn) -> ca.Function:
    """(q, v) -> d/dε integrate(q, ε v) at ε = 0 (see :meth:`Kinematics.configuration_rate`)."""
    q, v, eps = ca.SX.sym("q", dyn.nq), ca.SX.sym("v", dyn.nv), ca.SX.sym("eps")
    rate = ca.substitute(ca.jacobian(dyn.integrate(q, eps * v), eps), eps, 0)
    return ca.Function("configuration_rate", [q, v], [rate], ["q", "v"], ["q_dot"])


def clearance_floor(height: float, tau):
    """How high the swing foot must be at normalized time ``tau`` (0 at lift-off, 1 at landing)
    for a clearance ``height``: ``16 h τ² (1 − τ)²``, ``h`` at mid-step.

    Why this bump and not the parabola ``4 h τ (1 − τ)``: the parabola rises at once, so the
    trailing foot had to leave the ground at 4h/T from the impact on, or the first interval had
    to accelerate it without bound; a robot with a light body (the core prototype without rotor
    inertia) then chattered there on every mesh (measured at TL 0.3, effort: state error 0.023
    in the first interval on 10 intervals, 0.0085 on 16, every other interval < 2e-4). The bump
    starts and ends flat and lies below the parabola everywhere, so a gait that cleared the
    parabola clears it too."""
    return 16.0 * height * (tau * (1.0 - tau)) ** 2
