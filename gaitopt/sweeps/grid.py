"""The points of a sweep: a grid of step lengths × every other axis, cut into lines and segments.

A *line* is the grid's points that differ only in step length: one continuation path. Lines are
cut into segments of ~20 step lengths (:func:`segments`), each a job of its own.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from gaitopt import inputs
from gaitopt.problem.transcription import SCHEMES

STUDY_STEP_LENGTHS = tuple(np.round(np.arange(0.10, 0.9001, 0.01), 2))


STUDY_COSTS = ("swing-angle", "swing-velocity", "constant", "effort")


#: Solve-level parameters a grid may vary (besides robot parameters and the structural options).
SOLVE_AXES = (
    "cost",
    "friction",
    "torque_limit",
    "step_time",
    "velocity_limit",
    "position_bounds",
    "step_width",
    "posture",
)


STRUCTURE_AXES = ("scheme", "intervals", "degree", "impact_validity")


@dataclass(frozen=True)
class Grid:
    """The points of a sweep: step lengths × every combination of the other axes.

    ``robot_parameters`` maps a robot parameter (e.g. ``leg_length``) to the values to sweep.
    """

    robot: str = "compass"
    step_length: tuple[float, ...] = STUDY_STEP_LENGTHS
    #: Cost names or mixes ({name: weight}, e.g. with gaitopt.styles' Effort terms).
    cost: tuple[str | dict[str, float], ...] = STUDY_COSTS
    friction: tuple[float | None, ...] = (None,)
    torque_limit: tuple[float | None, ...] = (None,)
    step_time: tuple[tuple[float, float] | None, ...] = (None,)
    velocity_limit: tuple[float | None, ...] = (None,)
    #: Position-bound overrides by coordinate name, e.g. ({"hip_b": (-1.0, 1.0)}, None).
    position_bounds: tuple[dict[str, tuple[float, float]] | None, ...] = (None,)
    robot_parameters: dict[str, tuple[float, ...]] = field(default_factory=dict)
    #: Lateral distances between footprints (m), for 3D robots.
    step_width: tuple[float, ...] = (0.0,)
    #: Heading changes per step (rad, positive to the left), for free-flyer robots: a line with
    #: a non-zero turning solves two-step strides (see :mod:`gaitopt.sweeps.strides`).
    turning: tuple[float, ...] = (0.0,)
    #: Posture overrides (see :meth:`gaitopt.solving.solver.GaitSolver.spec`), e.g.
    #: ({"tilt": 15.0}, None); None keeps the robot's ``[posture]``.
    posture: tuple[dict[str, Any] | None, ...] = (None,)
    scheme: str = "lgr"
    intervals: int | None = None
    degree: int = 4
    impact_validity: bool = False

    def __len__(self) -> int:
        return len(self.step_length) * len(list(self.lines()))

    def lines(self) -> Iterator[Line]:
        """Every combination of the non-step-length axes, as a :class:`Line`."""
        names = sorted(self.robot_parameters)
        variants = itertools.product(*(self.robot_parameters[n] for n in names))
        for values in variants:
            params = dict(zip(names, (float(v) for v in values), strict=True))
            for *axes, turning in itertools.product(
                self.cost,
                self.friction,
                self.torque_limit,
                self.step_time,
                self.velocity_limit,
                self.position_bounds,
                self.step_width,
                self.posture,
                self.turning,
            ):
                cost, mu, torque, step_time, velocity, positions, width, posture = axes
                yield Line(
                    robot=self.robot,
                    robot_parameters=params,
                    structure=(self.scheme, self.intervals, self.degree, self.impact_validity),
                    solve={
                        "cost": cost,
                        "friction": mu,
                        "torque_limit": torque,
                        "step_time": step_time,
                        "velocity_limit": velocity,
                        "position_bounds": positions,
                        "step_width": float(width) or None,
                        "posture": dict(posture) if posture else None,
                    },
                    step_lengths=tuple(sorted(float(s) for s in self.step_length)),
                    turning=float(turning),
                )


@dataclass(frozen=True)
class Line:
    """Grid points that differ only in step length: one continuation path."""

    robot: str
    robot_parameters: dict[str, float]
    structure: tuple[str, int | None, int, bool]
    solve: dict[str, Any]
    step_lengths: tuple[float, ...]
    #: The plain collocation problem (no control rows between nodes or intervals): coarse sweeps
    #: (``refine=False``), whose gaits are not refined, solve it for speed.
    plain: bool = False
    #: Heading change per step (rad); non-zero: a line of strides (:mod:`gaitopt.sweeps.strides`).
    turning: float = 0.0
    #: An optional wall-clock cap (s) on each gait's refinement (``--budget``); None: its
    #: rounds and mesh sizes only (see :class:`gaitopt.solving.mesh.Budget`).
    budget: float | None = None

    @property
    def group(self) -> tuple:
        """Lines of a group share one built problem."""
        robot = (self.robot, tuple(sorted(self.robot_parameters.items())))
        return (*robot, self.structure, self.plain)


def validate_grid(grid: Grid) -> None:
    """Every axis of ``grid`` in range, before a file is touched (raises ``InputError``)."""
    inputs.choice(grid.scheme, "scheme", SCHEMES)
    if grid.intervals is not None:
        inputs.integer(grid.intervals, "intervals", inputs.INTERVALS)
    inputs.integer(grid.degree, "degree", inputs.DEGREES)
    if not grid.step_length:
        raise inputs.InputError("step_length: a sweep needs at least one step length")
    for name in ("friction", "torque_limit", "velocity_limit"):
        for value in getattr(grid, name):
            inputs.limits(**{name: value})
    for window in grid.step_time:
        if window is not None:
            inputs.step_time(window, "step_time")
    for turning in grid.turning:  # a robot that cannot turn is refused with the first spec
        inputs.number(turning, "turning")


def segments(line: Line, size: int) -> list[Line]:
    """A line cut into runs of about ``size`` step lengths, each a continuation path of its own.

    Why: one long line is one long job; segments keep every worker busy to the end, for the
    price of one cold start per segment."""
    steps = line.step_lengths
    n = max(1, round(len(steps) / max(1, size)))
    return [
        replace(line, step_lengths=tuple(float(x) for x in chunk))
        for chunk in np.array_split(steps, n)
    ]
