"""A turning stride: two consecutive steps whose heading changes by the same angle at every step.

The result type of :class:`gaitopt.solving.stride.StrideSolver` (see there for the stride NLP), kept
apart from the solver so that libraries can store and read strides without CasADi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from gaitopt.results.gait import Gait


@dataclass
class Stride:
    """Two consecutive steps of a turning gait: ``steps[0]`` (left stance, turning +ψ) and
    ``steps[1]`` (right stance, in its mirrored frame, where it turns −ψ)."""

    steps: tuple[Gait, Gait]
    turning: float  # ψ, the heading change of each step (rad, positive to the left)
    success: bool
    status: str
    iterations: int
    solve_seconds: float
    verification: dict[str, Any] = field(default_factory=dict)
    #: The stride NLP's primal/dual vectors, to warm-start a neighbouring stride.
    warm: dict[str, np.ndarray] | None = field(default=None, repr=False)

    @classmethod
    def of_steps(cls, a: Gait, b: Gait, verification: dict[str, Any]) -> Stride:
        """The stride whose steps were stored apart (in a library, in two files), without its
        solver state: success both steps', status and solve figures step A's (the stride's)."""
        return cls(
            steps=(a, b),
            turning=float(a.spec.turning),
            success=bool(a.success and b.success),
            status=a.status,
            iterations=int(a.iterations),
            solve_seconds=float(a.solve_seconds),
            verification=verification,
        )

    @property
    def heading_change(self) -> float:
        """The base's heading change over the stride, measured on the solution (rad): the yaw of
        the base at the end of step B, carried into step A's frame, minus its yaw at A's start.
        The next stride starts in that pose (the impact leaves the configuration unchanged)."""
        a, b = self.steps
        start = pin.XYZQUATToSE3(a.q[0][:7])
        end = step_b_to_world(b.q[-1][:7], a.spec.step_length, a.spec.step_width, self.turning)
        change = _yaw(end.rotation) - _yaw(start.rotation)
        return float(math.remainder(change, 2.0 * math.pi))

    @property
    def verified(self) -> bool | None:
        """Both steps verified (their dynamics, and the links between them)."""
        flags = [g.verified for g in self.steps]
        return None if None in flags else all(flags)

    @property
    def cost(self) -> float:
        return float(sum(g.cost for g in self.steps))

    @property
    def stride_time(self) -> float:
        return float(sum(g.step_time for g in self.steps))


def step_b_to_world(base_xyzquat: np.ndarray, step_length, step_width, turning) -> pin.SE3:
    """A base pose of step B (given in B's own mirrored frame) in step A's frame, by numeric
    Pinocchio: un-mirror (y ↦ −y, R ↦ P R P), then move by B's frame, which sits at A's landing
    point (TL, −W) turned by ψ."""
    P = np.diag([1.0, -1.0, 1.0])
    mirrored = pin.XYZQUATToSE3(np.asarray(base_xyzquat, dtype=float))
    unmirrored = pin.SE3(P @ mirrored.rotation @ P, P @ mirrored.translation)
    frame_b = pin.SE3(
        pin.rpy.rpyToMatrix(0.0, 0.0, turning), np.array([step_length, -step_width, 0])
    )
    return frame_b * unmirrored


def _yaw(R: np.ndarray) -> float:
    """Heading of the body's x axis on the ground (the ZYX yaw)."""
    return float(math.atan2(R[1, 0], R[0, 0]))
