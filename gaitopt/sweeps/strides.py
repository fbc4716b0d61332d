"""Turning lines of a sweep: strides (:mod:`gaitopt.solving.stride`) solved by continuation in step length.

A grid line with a non-zero ``turning`` (:attr:`gaitopt.sweeps.pipeline.Grid.turning`) is not a line of
one-step gaits: each of its points is a two-step stride. This module solves such a line the way
:mod:`gaitopt.sweeps.pipeline` solves straight ones, with what differs kept here:

- one start per line, not several: a stride's first point starts from the refined straight step
  of its spec (:meth:`StrideSolver.solve_spec` with no guess), and each next step length
  continues from the previous stride — its primal, multipliers and mesh (a warm start); a warm
  start that fails is retried from the straight step (cold);
- each stride is verified at the sweep's tolerance and, unless the sweep is coarse
  (``refine=False``), refined on one mesh for both steps until it meets it; it counts verified
  only if both steps and their links do (:attr:`Stride.verified`);
- both steps are stored, linked to each other, by :meth:`gaitopt.library.store.Library.add_stride` (see :mod:`gaitopt.sweeps.writer`):
  step A under the point's key, so the sweep's reports count a stride point once.

Why one start: a stride is the expensive solve of a sweep (measured on Bolt's refined
24-interval mesh: 21–24 s of IPOPT per stride, ~6 s for a straight step on it), and its first
point already continues from the straight step's optimum.
"""

from __future__ import annotations

from dataclasses import replace

from gaitopt.results.stride import Stride
from gaitopt.results.verify import DEFAULT_TOLERANCE, Tolerance
from gaitopt.solving.stride import StrideSolver
from gaitopt.sweeps.tasks import budget_of, solver_for, spec_of

#: This process's stride solvers, one per sweep solver (i.e. per group of lines).
_STRIDE_SOLVERS: dict[int, StrideSolver] = {}


def stride_solver(step_solver) -> StrideSolver:
    """The stride solver over ``step_solver``'s problem (built once per process and group)."""
    key = id(step_solver)
    if key not in _STRIDE_SOLVERS:
        _STRIDE_SOLVERS[key] = StrideSolver(step_solver)
    return _STRIDE_SOLVERS[key]


def solve_line(
    line, tolerance: Tolerance | None = None, refine: bool = True
) -> dict[float, list[Stride]]:
    """Every point of a turning ``line`` (a :class:`gaitopt.sweeps.pipeline.Line`), ascending in step
    length, each warm from the previous one; {step length: [stride]} without solver state
    (small to send between processes). Each stride's ``verification["solves"]["start"]`` says
    how it started: ``"stride"`` (warm from its neighbour) or ``"step"`` (cold)."""
    tolerance = tolerance or DEFAULT_TOLERANCE
    strides = stride_solver(solver_for(line))
    budget = budget_of(line)
    out: dict[float, list[Stride]] = {}
    previous: Stride | None = None
    for step_length in line.step_lengths:
        spec = spec_of(line, step_length)
        stride = None
        if previous is not None and previous.success:
            stride = strides.solve_spec(
                spec,
                line.turning,
                guess=previous,
                refine=refine,
                tolerance=tolerance,
                budget=budget,
            )
        if stride is None or not stride.success:
            stride = strides.solve_spec(
                spec, line.turning, refine=refine, tolerance=tolerance, budget=budget
            )
        previous = stride
        out[step_length] = [_strip(stride)]
    return out


def _strip(stride: Stride) -> Stride:
    """A stride without solver state (its own and its steps')."""
    steps = tuple(replace(step, warm=None) for step in stride.steps)
    return replace(stride, warm=None, steps=steps)
