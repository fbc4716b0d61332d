"""The worker side of a sweep: one solver per group of lines and process, and the tasks it runs.

Every function here runs in a worker (a local process or a Dask worker) and returns gaits;
only the sweep's main process writes the library (:mod:`gaitopt.sweeps.writer`). One problem is
built per robot variant and resolution (per worker) and re-solved with new parameters (the
pattern behind C-FROST's Cassie library), never rebuilt per gait.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from gaitopt.model import posture as posture_model
from gaitopt.model.robot import load_robot, pendulum_step_time
from gaitopt.problem.formulation import GaitProblem
from gaitopt.results.gait import Gait, GaitSpec
from gaitopt.results.verify import DEFAULT_TOLERANCE, Tolerance
from gaitopt.solving.mesh import Budget, verified_smoothing
from gaitopt.solving.solver import GaitSolver
from gaitopt.solving.stride import _turning
from gaitopt.styles.synthesis import add_terms, used_terms
from gaitopt.sweeps.grid import Grid, Line

_SOLVERS: dict[tuple, Any] = {}


def solver_for(line: Line):
    """This process's solver for the line's group (its other mesh sizes: ``.on_mesh``)."""
    # only the style/Effort terms the line's cost uses are registered (see add_terms)
    terms = used_terms(line.solve["cost"])
    options = posture_model.problem_options(line.solve.get("posture"))
    key = (line.group, terms, *options.values())
    if key not in _SOLVERS:
        scheme, intervals, degree, impact_validity = line.structure
        robot = load_robot(line.robot, **line.robot_parameters)
        plain = {"control_samples": 0, "continuous_control": False, "smoothing_term": False}
        plain = plain if line.plain else {}
        problem = GaitProblem(
            robot,
            scheme,
            intervals,
            degree,
            impact_validity=impact_validity,
            **options,
            **plain,
        )
        _SOLVERS[key] = GaitSolver(add_terms(problem, terms) if terms else problem)
    return _SOLVERS[key]


def strip(gait: Gait) -> Gait:
    """A gait without solver internals, small to send between processes."""
    return replace(gait, warm=None)


def spec_of(line: Line, step_length: float) -> GaitSpec:
    """The spec a point will have (to find it in the library when resuming)."""
    solver = solver_for(line)
    spec = solver.spec(step_length, **solve_kwargs(line))
    if line.turning:  # a line of strides; GaitError (one line) where the robot cannot turn
        spec = replace(spec, turning=_turning(solver.problem.robot, line.turning))
    return spec


def budget_of(line: Line) -> Budget:
    """The refinement budget of the line's gaits (its rounds and sizes, and ``--budget``)."""
    return Budget(seconds=line.budget)


def solve_kwargs(line: Line) -> dict[str, Any]:
    return {k: v for k, v in line.solve.items() if v is not None}


def default_starts(grid: Grid) -> list[tuple[float, bool]]:
    """Two passes per line: a fast step-time guess (the legs' pendulum time) climbing in step
    length, and a slow one (near the upper step-time bound) descending — both guesses, both
    directions, at half the cost of every combination (pass ``starts`` for more)."""
    robot = load_robot(grid.robot)
    fast = pendulum_step_time(robot)
    slow = 0.97 * robot.description.bounds.step_time[1]
    return [(round(float(fast), 3), False), (round(float(slow), 3), True)]


def run_pass(line: Line, step_time_guess: float | None, descending: bool) -> list[Gait]:
    """One continuation pass along a line; a failed warm start is retried cold."""
    solver = solver_for(line)
    order = line.step_lengths[::-1] if descending else line.step_lengths
    out, previous = [], None
    for step_length in order:
        spec = solver.spec(step_length, **solve_kwargs(line))
        gait = None
        if previous is not None and previous.success:
            gait = solver.solve_spec(spec, guess=previous, **_pass_kwargs(line))
        if gait is None or not gait.success:
            gait = solver.solve_spec(spec, step_time_guess=step_time_guess, **_pass_kwargs(line))
        previous = gait
        out.append(strip(gait))
    return out


def _pass_kwargs(line: Line) -> dict[str, bool]:
    """A pass solves the plain problem, unverified; a plain line's (a coarse sweep's, never
    refined) also without the tolerance's back-offs."""
    return {"verify": False, "coarse": True, "backoff": not line.plain}


def retry_point(line: Line, spec: GaitSpec, neighbours: list[Gait]) -> Gait:
    """Try each neighbour (nearest first) as a guess; the last failure if none works."""
    solver = solver_for(line)
    gait = None
    for neighbour in neighbours:
        gait = solver.solve_spec(spec, guess=neighbour, **_pass_kwargs(line))
        if gait.success:
            break
    return strip(gait)


def verify_many(
    line: Line,
    gaits: list[Gait],
    tolerance: Tolerance | None = None,
    refine: bool = True,
    neighbours: list[Gait] = (),
    predicted: list[Gait] = (),
) -> list[Gait]:
    """Verify each gait against ``tolerance``; with ``refine``, refine the meshes of those that
    miss it (CVODES verification: the sweep's engine). Returned gaits keep their solver state
    (strip them before sending them far).

    ``neighbours``: refined, verified gaits of the neighbouring step length. A gait near one of
    them in step time is first re-solved on that neighbour's mesh, warm-started with its primal
    and multipliers (continuation on the refined mesh: often one solve instead of a refinement).
    ``predicted``: refined, verified gaits of a point farther along the line (a segment that
    starts on its own, :mod:`gaitopt.sweeps.schedule`); a gait with no neighbour to continue
    from is solved at the resolution of the one nearest to it in step time (:func:`start_on`)
    instead of being refined up from its own mesh. A later candidate near (in step time) a gait an
    earlier one started so reuses it, as two candidates with one guide do.

    Why reuse: the pass's candidates are distinct on 10 intervals (cost to 1e-4), but where the
    coarse mesh cannot resolve the motion they are one optimum refined (the study grid's
    swing-angle anchors: up to two candidates each, all at T = 3 s, one stored gait each; the
    15 anchors took 96.2 s CPU with a start per candidate, 54.3 s with the reuse)."""
    tolerance = tolerance or DEFAULT_TOLERANCE
    solver = solver_for(line)
    out, continued, started = [], {}, []
    for gait in gaits:
        solver.verify(gait, engine="casadi", tolerance=tolerance)
        before = gait.verification.get("max_state_error")
        if refine and gait.success and not gait.verified:
            guide = _guide(gait, neighbours)
            if guide is not None and continued.get(id(guide)) is not None:
                out.append(continued[id(guide)])  # the very solve an earlier candidate made
                continue
            refined = None if id(guide) in continued else _continue(line, gait, guide, tolerance)
            if guide is not None:
                continued[id(guide)] = refined  # None: that continuation failed; refine instead
            elif predicted:
                same = _guide(gait, started)
                if same is not None:
                    out.append(same)  # an earlier candidate's start reached this branch
                    continue
                model = _nearest(gait, predicted)
                refined = start_on(solver, gait, model, tolerance, budget_of(line))
                started += [refined] if refined is not None else []
            gait = refined or solver.refine(gait, tolerance, budget_of(line), engine="casadi")
        gait.verification["first_mesh_error"] = before  # the sweep's first solve, on its mesh
        out.append(gait)
    return out


def start_on(
    solver, coarse: Gait, model: Gait, tolerance: Tolerance, budget: Budget | None = None
) -> Gait | None:
    """``coarse`` (a pass's gait) re-solved on as many intervals as ``model``, a verified gait of
    another point of its line, spread evenly, with ``model``'s smoothing, then refined from there
    (keeping that smoothing, as continuation does); None if that solve fails or the gait does
    not verify.

    Why: a refinement climbs from the pass's 10 intervals through a dozen rounds (measured on
    the study grid's swing-angle line, cold: 8-15 rounds and 400-960 IPOPT iterations per point),
    while the resolution that verified at another point of the line is close to what this point
    needs: 1-4 rounds, the same optima to 0.06 %. Why evenly, not on ``model``'s own mesh: that
    one is concentrated where *its* motion is sharp, which moves with the step length, and the
    pass's 10-interval gait resampled onto it is a poor guess. Measured from TL 0.10's 80
    intervals, CPU seconds of the whole start (problems built already): TL 0.53 3.7 s, 0.63 3.9,
    0.73 8.3, 0.85 6.6 evenly, against 13.7 s at TL 0.73 on the seed's mesh (the study grid's
    15 swing-angle anchors took 137.5 s that way). Why the pass's own gait rather than ``model``
    as the guess: it is the branch the passes found at this point, where ``model`` is another
    point's."""
    n = model.spec.intervals
    family = solver.on_mesh(n, model.spec.degree)
    spec = replace(coarse.spec, intervals=n, degree=model.spec.degree)
    start = family.solve_spec(
        spec,
        guess=coarse,
        mesh=np.full(n, 1.0 / n),
        smoothing=verified_smoothing(model),
        engine="casadi",
        tolerance=tolerance,
    )
    if not start.success:
        return None
    gait = family.refine(start, tolerance, budget, engine="casadi", relax=False)
    return gait if gait.verified else None


def _nearest(gait: Gait, others: list[Gait]) -> Gait:
    return min(others, key=lambda g: abs(g.step_time - gait.step_time))


def _guide(coarse: Gait, neighbours) -> Gait | None:
    """The verified neighbour nearest to ``coarse`` in step time (within 20 %), if any.

    Two candidates of a point with the same guide continue alike: the continued solve starts
    from the guide's primal and multipliers on its mesh, not from the candidate. So the second
    reuses the first's result instead of repeating it (measured on the swing-angle line, TL
    0.52-0.59, where both passes give a coarse candidate: every point solved and refined twice
    into the same gait)."""
    near = [
        g
        for g in neighbours
        if g.verified
        and g.warm is not None
        and abs(g.step_time - coarse.step_time) <= 0.2 * coarse.step_time
    ]
    return min(near, key=lambda g: abs(g.step_time - coarse.step_time)) if near else None


def _continue(line: Line, coarse: Gait, guide: Gait | None, tolerance) -> Gait | None:
    """``coarse``'s point re-solved on the mesh of ``guide`` (see :func:`_guide`), then refined
    from there (:meth:`GaitSolver.continue_from`); None without a guide or if that solve fails."""
    if guide is None:
        return None
    solver = solver_for(line)
    return solver.continue_from(coarse.spec, guide, tolerance, budget_of(line), engine="casadi")
