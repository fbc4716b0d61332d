"""Sweeps: a grid of gait problems solved by continuation, multi-start, in parallel, into a library.

How a sweep runs, and why:

1. The grid is cut into *lines*: all points that differ only in step length, and lines into
   segments of ~20 step lengths. Along a segment each solution warm-starts the next
   (continuation), so most solves take a few iterations. One problem is built per robot variant
   and resolution (per worker) and re-solved with new parameters (the pattern behind C-FROST's
   Cassie library), never rebuilt per gait.
2. A grid point can have several local optima that look different (e.g. a fast single-swing step and
   a slow one near the step-time bound). Each segment is run from several starts — a step-time
   guess and a direction — and the distinct optima of a point are kept as distinct gaits
   (branches), lowest cost first.
3. A point no start solved is retried from its nearest solved neighbours before it is called
   infeasible (and then stored as such).
4. Every kept gait is verified (forward simulation, see :mod:`gaitopt.verify`) and, unless the
   sweep is coarse, its mesh refined until it is; the segments of a line are refined one after
   the other, each from the refined gaits where the one before it ended (see :func:`_pipeline`).
   Lower branches are then followed back along the line (:func:`follow_back`), in a job beside
   the next segment's refinement; a segment's gaits are written to the library once the segment
   after it has been followed back into it too. A restarted sweep skips the lines its library
   already holds whole, and never stores a point twice.

Work runs on local processes by default, on a Dask cluster with ``executor="dask"``, or in-process
with ``executor="serial"``. Only the main process writes the library.
"""

from __future__ import annotations

import itertools
import os
import signal
import sqlite3
import sys
import threading
import time
from collections import defaultdict
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor
from concurrent.futures import as_completed as futures_as_completed
from concurrent.futures import wait as futures_wait
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from gaitopt import inputs
from gaitopt.gait import Gait, GaitSpec
from gaitopt.verify import DEFAULT_TOLERANCE, Tolerance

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
    #: a non-zero turning solves two-step strides (see :mod:`gaitopt.stride_sweep`).
    turning: tuple[float, ...] = (0.0,)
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
                self.turning,
            ):
                cost, mu, torque, step_time, velocity, positions, width = axes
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
    #: Heading change per step (rad); non-zero: a line of strides (:mod:`gaitopt.stride_sweep`).
    turning: float = 0.0

    @property
    def group(self) -> tuple:
        """Lines of a group share one built problem."""
        robot = (self.robot, tuple(sorted(self.robot_parameters.items())))
        return (*robot, self.structure, self.plain)


# --- worker side: one solver per group and process ---------------------------------------------
_SOLVERS: dict[tuple, Any] = {}


def _solver(line: Line):
    """This process's solver for the line's group (its other mesh sizes: ``.on_mesh``)."""
    from gaitopt.problem import GaitProblem
    from gaitopt.robot import load_robot
    from gaitopt.solver import GaitSolver
    from gaitopt.styles.synthesis import add_terms, uses_terms

    styled = uses_terms(line.solve["cost"])  # style/Effort terms are registered only if used
    key = (line.group, styled)
    if key not in _SOLVERS:
        scheme, intervals, degree, impact_validity = line.structure
        robot = load_robot(line.robot, **line.robot_parameters)
        plain = {"control_samples": 0, "continuous_control": False, "smoothing_term": False}
        plain = plain if line.plain else {}
        problem = GaitProblem(
            robot, scheme, intervals, degree, impact_validity=impact_validity, **plain
        )
        _SOLVERS[key] = GaitSolver(add_terms(problem) if styled else problem)
    return _SOLVERS[key]


def _strip(gait: Gait) -> Gait:
    """A gait without solver internals, small to send between processes."""
    return replace(gait, warm=None)


def run_pass(line: Line, step_time_guess: float | None, descending: bool) -> list[Gait]:
    """One continuation pass along a line; a failed warm start is retried cold."""
    solver = _solver(line)
    order = line.step_lengths[::-1] if descending else line.step_lengths
    out, previous = [], None
    for step_length in order:
        spec = solver.spec(step_length, **_solve_kwargs(line))
        gait = None
        if previous is not None and previous.success:
            gait = solver.solve_spec(spec, guess=previous, **_pass_kwargs(line))
        if gait is None or not gait.success:
            gait = solver.solve_spec(spec, step_time_guess=step_time_guess, **_pass_kwargs(line))
        previous = gait
        out.append(_strip(gait))
    return out


def _pass_kwargs(line: Line) -> dict[str, bool]:
    """A pass solves the plain problem, unverified; a plain line's (a coarse sweep's, never
    refined) also without the tolerance's back-offs."""
    return {"verify": False, "coarse": True, "backoff": not line.plain}


def retry_point(line: Line, spec: GaitSpec, neighbours: list[Gait]) -> Gait:
    """Try each neighbour (nearest first) as a guess; the last failure if none works."""
    solver = _solver(line)
    gait = None
    for neighbour in neighbours:
        gait = solver.solve_spec(spec, guess=neighbour, **_pass_kwargs(line))
        if gait.success:
            break
    return _strip(gait)


def verify_many(
    line: Line,
    gaits: list[Gait],
    tolerance: Tolerance | None = None,
    refine: bool = True,
    neighbours: list[Gait] = (),
) -> list[Gait]:
    """Verify each gait against ``tolerance``; with ``refine``, refine the meshes of those that
    miss it (CVODES verification: the sweep's engine). Returned gaits keep their solver state
    (strip them before sending them far).

    ``neighbours``: refined, verified gaits of the neighbouring step length. A gait near one of
    them in step time is first re-solved on that neighbour's mesh, warm-started with its primal
    and multipliers (continuation on the refined mesh: often one solve instead of a refinement)."""
    tolerance = tolerance or DEFAULT_TOLERANCE
    solver = _solver(line)
    out, continued = [], {}
    for gait in gaits:
        solver.verify(gait, engine="casadi", tolerance=tolerance)
        before = gait.verification.get("max_state_error")
        if refine and gait.success and not gait.verified:
            guide = _guide(gait, neighbours)
            if guide is not None and continued.get(id(guide)) is not None:
                out.append(continued[id(guide)])  # the very solve an earlier candidate made
                continue
            refined = None if id(guide) in continued else _continue(solver, gait, guide, tolerance)
            if guide is not None:
                continued[id(guide)] = refined  # None: that continuation failed; refine instead
            gait = refined or solver.refine(gait, tolerance, engine="casadi")
        gait.verification["first_mesh_error"] = before  # the sweep's first solve, on its mesh
        out.append(gait)
    return out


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


def _continue(solver, coarse: Gait, guide: Gait | None, tolerance) -> Gait | None:
    """``coarse``'s point re-solved on the mesh of ``guide`` (see :func:`_guide`), then refined
    from there (:meth:`GaitSolver.continue_from`); None without a guide or if that solve fails."""
    if guide is None:
        return None
    return solver.continue_from(coarse.spec, guide, tolerance, engine="casadi")


def _solve_kwargs(line: Line) -> dict[str, Any]:
    return {k: v for k, v in line.solve.items() if v is not None}


# --- executors ---------------------------------------------------------------------------------
class _Serial:
    """Runs each task at submit time (debugging, tests, one-core machines)."""

    def submit(self, fn, *args) -> Future:
        future: Future = Future()
        future.set_result(fn(*args))
        return future

    def as_completed(self, futures: Iterable) -> Iterator:
        return iter(list(futures))

    def wait_any(self, futures: list) -> list:
        return futures

    def close(self) -> None:
        pass

    def abort(self) -> None:
        pass


def _worker_init(parent: int) -> None:
    """Workers end with the sweep (any signal, kill -9 too) and leave Ctrl-C to it: the main
    process stops them and reports what was kept."""
    from gaitopt.lifetime import die_with_parent

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)


class _Local:
    def __init__(self, workers: int | None) -> None:
        self.pool = ProcessPoolExecutor(
            max_workers=workers or os.cpu_count(),
            initializer=_worker_init,
            initargs=(os.getpid(),),
        )

    def submit(self, fn, *args) -> Future:
        return self.pool.submit(fn, *args)

    def as_completed(self, futures: Iterable) -> Iterator:
        return futures_as_completed(list(futures))

    def wait_any(self, futures: list) -> list:
        return list(futures_wait(futures, return_when=FIRST_COMPLETED).done)

    def close(self) -> None:
        self.pool.shutdown()

    def abort(self) -> None:
        """Drop queued work and stop the workers now (Ctrl-C)."""
        processes = list((self.pool._processes or {}).values())  # no public way to stop them
        self.pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(5)


class _Dask:
    """A Dask ``distributed`` cluster: tasks go to its workers, results come back here."""

    def __init__(self, scheduler: str | None, workers: int | None) -> None:
        from distributed import Client, LocalCluster

        if scheduler:
            self.cluster = None
            try:
                self.client = Client(scheduler, timeout=DASK_CONNECT_SECONDS)
            except (OSError, TimeoutError) as exc:
                raise ValueError(
                    f"--scheduler {scheduler}: no Dask scheduler answered within "
                    f"{DASK_CONNECT_SECONDS:g} s ({type(exc).__name__}); check the address"
                ) from None
        else:
            self.cluster = LocalCluster(
                n_workers=workers or os.cpu_count(), threads_per_worker=1, processes=True
            )
            self.client = Client(self.cluster)

    def submit(self, fn, *args):
        return self.client.submit(fn, *args, pure=False)

    def as_completed(self, futures: Iterable) -> Iterator:
        from distributed import as_completed

        return as_completed(list(futures))

    def wait_any(self, futures: list) -> list:
        from distributed import wait

        return list(wait(futures, return_when="FIRST_COMPLETED").done)

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def abort(self) -> None:
        self.close()


#: Seconds to wait for a Dask scheduler given with ``scheduler=``.
DASK_CONNECT_SECONDS = 10.0


def make_executor(kind: str = "local", workers: int | None = None, scheduler: str | None = None):
    if kind == "serial":
        return _Serial()
    if kind == "local":
        return _Local(workers)
    if kind == "dask":
        return _Dask(scheduler, workers)
    raise ValueError(f"unknown executor {kind!r}; choose 'local', 'serial' or 'dask'")


# --- the sweep ---------------------------------------------------------------------------------
@dataclass
class SweepReport:
    """What a sweep left in its library. "Verified" counts points with at least one gait that
    met the tolerance; ``n_success`` counts points the solver converged at, verified or not."""

    n_total: int
    n_verified: int
    n_verified_by_cost: dict[str, int]
    n_success: int
    n_success_by_cost: dict[str, int]
    n_gaits: int
    n_verified_gaits: int
    n_dropped: int
    n_skipped: int
    wall_seconds: float
    library: str
    #: Gaits solved but not stored (a storage error), with the first error; 0 and None normally.
    n_unstored: int = 0
    store_error: str | None = None
    interrupted: bool = False

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def default_starts(grid: Grid) -> list[tuple[float, bool]]:
    """Two passes per line: a fast step-time guess (the legs' pendulum time) climbing in step
    length, and a slow one (near the upper step-time bound) descending — both guesses, both
    directions, at half the cost of every combination (pass ``starts`` for more)."""
    from gaitopt.robot import load_robot
    from gaitopt.solver import pendulum_step_time

    robot = load_robot(grid.robot)
    fast = pendulum_step_time(robot)
    slow = 0.97 * robot.description.bounds.step_time[1]
    return [(round(float(fast), 3), False), (round(float(slow), 3), True)]


def sweep(
    grid: Grid,
    library: str | os.PathLike,
    *,
    executor: str = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    starts: list[tuple[float, bool]] | None = None,
    segment: int = 20,
    tolerance: Tolerance | float | None = None,
    refine: bool = True,
    progress: bool = False,
) -> SweepReport:
    """Solve every point of ``grid`` into the library file ``library`` (see the module docstring).

    Work is pipelined per segment of a line: as soon as every start of a segment is back, its
    points are deduplicated, retried if unsolved, verified and written, while other segments are
    still being solved. A kill loses only the segments in flight (a finished segment is held
    until the next one on its line has been followed back into it, and stored on an error or
    Ctrl-C). Every kept
    gait is verified against ``tolerance`` (default :data:`gaitopt.verify.DEFAULT_TOLERANCE`, or
    a state tolerance) and, unless ``refine=False``, its mesh refined until it meets it; branches
    are compared after refinement and those that do not survive it are dropped (see
    :func:`finish_segment`)."""
    from gaitopt.library import Library
    from gaitopt.solver import as_tolerance

    start = time.perf_counter()
    validate_grid(grid)
    tolerance = DEFAULT_TOLERANCE if tolerance is None else as_tolerance(tolerance)
    executor = inputs.choice(executor, "executor", ("local", "serial", "dask"))
    if workers is not None:
        workers = inputs.integer(workers, "workers", inputs.WORKERS)
    lines = [replace(line, plain=not refine) for line in grid.lines()]
    for line in lines:  # every request is checked before a file is touched or a solve is run
        for step_length in line.step_lengths:
            _spec_of(line, step_length)
    with Library(library, create=True) as store:  # closed however the sweep ends
        store.check_writable()  # a library that cannot be written fails now, not after solves
        starts = starts or default_starts(grid)
        todo = [line for line in lines if not _line_done(store, line)]
        skipped = len(grid) - len(todo) * len(grid.step_length)
        parts = [part for line in todo for part in _segments(line, segment)]
        unstored: list[str] = []
        try:
            pool = make_executor(executor, workers, scheduler)
            _run(pool, store, parts, starts, progress, (tolerance, refine), unstored)
        except KeyboardInterrupt:
            report = _report(store, grid, skipped, time.perf_counter() - start, library, unstored)
            report.interrupted = True
            raise SweepInterrupted(report) from None
        return _report(store, grid, skipped, time.perf_counter() - start, library, unstored)


def _run(pool, store, parts, starts, progress: bool, checking: tuple, unstored: list[str]) -> None:
    """The pipeline on ``pool``; on Ctrl-C the queued work is dropped and the workers stopped."""
    bar = _progress(sum(len(p.step_lengths) for p in parts), progress)
    try:
        _pipeline(pool, store, parts, starts, bar, checking, unstored)
    except KeyboardInterrupt:
        pool.abort()
        raise
    finally:
        pool.close()
        bar.close()


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: every gait stored so far is kept; ``report`` says how many."""

    def __init__(self, report: SweepReport) -> None:
        super().__init__("sweep interrupted")
        self.report = report


def _line_done(store, line: Line) -> bool:
    return all(store.has(_spec_of(line, s)) for s in line.step_lengths)


def _spec_of(line: Line, step_length: float) -> GaitSpec:
    """The spec a point will have (to find it in the library when resuming)."""
    spec = _solver(line).spec(step_length, **_solve_kwargs(line))
    return _turning_spec(line, spec) if line.turning else spec


def _turning_spec(line: Line, spec: GaitSpec) -> GaitSpec:
    from gaitopt.stride_sweep import turning_spec

    return turning_spec(_solver(line), spec, line.turning)


def _pipeline(
    pool, store, parts: list[Line], starts, bar, checking: tuple, unstored: list[str]
) -> None:
    """Passes → (per segment, when all its passes are back and the segment before it on its line
    is finished) finish → follow back → store.

    Why wait for the segment before: its last point's refined, verified gaits start the next
    segment's refinement (continuation on the refined mesh). Refined cold, a segment's first
    point cost the swing-angle line most of its time (measured, study grid: 41-119 s at TL
    0.10, 0.31, 0.51 and 0.71, against 0-7 s for a continued point). Lines still run in
    parallel, and the passes of all segments at once. A finished segment's lower branches are
    followed back (:func:`follow_back`) in a job beside the next segment's finish, once the
    segment before it has been followed back too (its costs are then final); a segment is
    stored once the one after it has been followed back into it (a line's last at once).

    A gait that cannot be stored (disk full, a damaged file) is counted in ``unstored`` with its
    error and the sweep goes on: one storage error never costs the other gaits."""
    from gaitopt.stride_sweep import solve_line, store_line

    tolerance, refine = checking
    runs: dict[int, list[list[Gait]]] = defaultdict(list)
    ready: dict[int, dict[float, list[Gait]]] = {}  # segments whose passes are all back
    tails: dict[int, list[Gait]] = {}  # finished segments' last verified gaits, for the next
    lowest: dict[int, dict[float, Gait | None]] = {}  # finished, to be followed back
    held: dict[int, dict[float, list[Gait]]] = {}  # finished, stored when the next is followed
    followed: set[int] = set()
    before = _segment_before(parts)
    after = {b: i for i, b in enumerate(before) if b is not None}
    jobs = {}

    def submit_finish(i: int) -> None:
        if i not in ready or (before[i] is not None and before[i] not in tails):
            return
        seed = tails.pop(before[i]) if before[i] is not None else []
        jobs[pool.submit(finish_segment, parts[i], ready.pop(i), *checking, seed)] = ("finish", i)

    def submit_follow(i: int) -> None:
        prev = before[i]
        if i not in lowest or (prev is not None and prev not in followed):
            return
        behind = _lowest_costs(held[prev]) if prev is not None else None
        args = (parts[i], lowest.pop(i), tolerance, behind)
        jobs[pool.submit(follow_back, *args)] = ("follow", i)

    def followed_back(i: int, found: dict[float, Gait]) -> None:
        prev = before[i]
        for step, gait in found.items():
            points = held[i] if step in held[i] else held[prev]
            points[step] = add_branch(points[step], gait)
        followed.add(i)
        if prev is not None:
            _store_segment(store, parts[prev], held.pop(prev), bar, unstored)
        if i not in after:
            _store_segment(store, parts[i], held.pop(i), bar, unstored)
        else:
            submit_follow(after[i])

    for i, part in enumerate(parts):
        if part.turning:  # a line of strides: one job solves, refines and verifies it
            jobs[pool.submit(solve_line, part, *checking)] = ("strides", i)
            continue
        for guess, descending in starts:
            jobs[pool.submit(run_pass, part, guess, descending)] = ("pass", i)
    try:
        while jobs:
            for future in pool.wait_any(list(jobs)):
                kind, i = jobs.pop(future)
                if kind == "strides":
                    store_line(store, parts[i], future.result(), unstored)
                    bar.update(len(parts[i].step_lengths))
                elif kind == "pass":
                    runs[i].append(future.result())
                    if len(runs[i]) == len(starts):
                        ready[i] = {
                            s: _distinct(g) or [g[0]] for s, g in _by_point(runs.pop(i)).items()
                        }
                        submit_finish(i)
                elif kind == "finish":
                    finished = future.result()
                    held[i] = finished.points
                    if i in after:
                        tails[i] = finished.tail
                        submit_finish(after[i])
                    if refine:
                        lowest[i] = finished.lowest
                        submit_follow(i)
                    else:
                        followed_back(i, {})
                else:
                    followed_back(i, future.result())
    finally:  # an error or Ctrl-C: the finished segments still held are stored all the same
        for i, points in held.items():
            _store_segment(store, parts[i], points, bar, unstored)


def _lowest_costs(points: dict[float, list[Gait]]) -> dict[float, float | None]:
    return {step: _lowest_cost(gaits) for step, gaits in points.items()}


def _segment_before(parts: list[Line]) -> list[int | None]:
    """For each segment, the index of the one before it on the same line (None for a line's
    first segment, and for stride lines, which are one job each)."""
    out: list[int | None] = []
    for i, part in enumerate(parts):
        prev = parts[i - 1] if i else None
        same = prev is not None and not part.turning and not prev.turning
        same = same and replace(prev, step_lengths=()) == replace(part, step_lengths=())
        out.append(i - 1 if same else None)
    return out


def _store_segment(store, part: Line, points: dict, bar, unstored: list[str]) -> None:
    for step_length, gaits in points.items():
        point = _spec_of(part, step_length)
        for branch, gait in enumerate(gaits):
            store_or_count(unstored, store.add, gait, branch=branch, point=point)
        bar.update(1)


def store_or_count(unstored: list[str], add, *args, **kwargs) -> None:
    """``add(*args, **kwargs)`` (a library write); a storage error (disk full, a damaged file)
    is counted in ``unstored`` with its message instead of raised, so the sweep goes on."""
    try:
        add(*args, **kwargs)
    except (sqlite3.Error, OSError, ValueError) as exc:
        unstored.append(f"{type(exc).__name__}: {exc}")


@dataclass
class FinishedSegment:
    """A refined segment: each point's kept branches (stripped, ready to store), the verified
    gaits of its last point with their solver state (``tail``: the next segment's start), and
    each point's lowest verified gait with its solver state (``lowest``, None where none
    verified), from which :func:`follow_back` follows lower branches back."""

    points: dict[float, list[Gait]]
    tail: list[Gait]
    lowest: dict[float, Gait | None] = field(default_factory=dict)


def finish_segment(
    line: Line,
    candidates: dict[float, list[Gait]],
    tolerance: Tolerance | float | None = None,
    refine: bool = True,
    seed: list[Gait] = (),
) -> FinishedSegment:
    """Retry the segment's unsolved points from their nearest solved neighbours, verify (and
    refine) every candidate, then keep each point's distinct optima *after* refinement.

    Why after: two coarse-mesh optima may refine to one gait, and a coarse optimum may be an
    artifact of its mesh that no refined mesh confirms. A point keeps its verified branches
    (distinct, lowest cost first); only if none verified does it keep its best unverified gait,
    marked as such. ``seed``: refined, verified gaits of the step length before the segment's
    first (the previous segment's ``tail``), which its first point continues from. Lower
    branches are followed back afterwards, in a job of their own (:func:`follow_back`), so the
    next segment's refinement need not wait for it."""
    from gaitopt.solver import as_tolerance

    tolerance = as_tolerance(tolerance) if tolerance is not None else DEFAULT_TOLERANCE
    solved = [s for s, g in candidates.items() if g[0].success]
    for s, kept in candidates.items():
        if kept[0].success or not solved:
            continue
        nearest = sorted(solved, key=lambda t: abs(t - s))[:3]
        candidates[s] = [retry_point(line, kept[0].spec, [candidates[t][0] for t in nearest])]
    refined, previous = {}, list(seed)
    for s in sorted(candidates):  # along the segment: each point continues from the last
        refined[s] = verify_many(line, candidates[s], tolerance, refine, previous)
        previous = [g for g in refined[s] if g.verified]
    out = {s: keep_branches([_strip(g) for g in gaits]) for s, gaits in refined.items()}
    tail = [g for g in refined[max(refined)] if g.verified]
    lowest = {s: _lowest(gaits) for s, gaits in refined.items()} if refine else {}
    return FinishedSegment(out, tail, lowest)


def follow_back(
    line: Line,
    lowest: dict[float, Gait | None],
    tolerance: Tolerance,
    behind: dict[float, float | None] | None = None,
) -> dict[float, Gait]:
    """The lower gaits :func:`extend_back` finds for a finished segment (``lowest``: its
    points' lowest verified gaits, with solver state) and for the segment before it
    (``behind``: that one's lowest verified costs), by step length, stripped, to be added to
    the stored branches (:func:`add_branch`).

    Why a job of its own: following back took an eighth of the swing-angle line's serial time
    (40 s of 317 s, measured), all of it on the line's critical path while it ran inside the
    segment's finish; as its own job it runs beside the next segment's refinement."""
    refined = {s: [g] if g is not None else [] for s, g in lowest.items()}
    found = extend_back(line, refined, tolerance, behind)
    for s, gaits in refined.items():
        if gaits and gaits[0] is not lowest[s]:  # extend_back inserts what it finds first
            found[s] = gaits[0]
    return {s: _strip(g) for s, g in found.items()}


#: A cost that falls by more than this many times its fall at the step before (and by more than
#: :func:`_lower` asks) marks a new, lower branch that :func:`extend_back` follows back.
DROP = 2.0


def extend_back(
    line: Line,
    refined: dict[float, list[Gait]],
    tolerance: Tolerance,
    behind: dict[float, float | None] | None = None,
) -> dict[float, Gait]:
    """Follow a lower branch back along the line: where the lowest verified cost drops sharply
    from one step length to the next, that lower gait is continued to the step length before,
    and kept there if it verifies lower (by more than 0.1 %, :func:`_lower`) than what that point
    has, then on back — past the segment's first point into ``behind``, the lowest verified costs
    of the segment before it (None where a point has none). Returns the gaits so found for
    ``behind``'s step lengths (the caller adds them to that segment); those for the segment's own
    points are inserted into ``refined``.

    Why: continuation follows one branch up the line until it is worse than another, so the
    point where the lower branch takes over is the first the sweep finds it at, not the first
    it exists at. Measured on the study grid's swing-angle line: a branch that continuation
    reached at TL 0.50 (-3.030, where TL 0.49 had -2.569) was followed back to TL 0.37 (TL 0.45:
    -3.055 -> -3.316), another from TL 0.64 back to 0.58 (TL 0.63: -0.900 -> -2.125): 19 points
    got a lower gait. Why across the segment's start: where continuation happens to reach the
    lower branch at a segment's first point (TL 0.51, once the velocity margin changed which
    solves refine), a walk that stops there left TL 0.37-0.50 up to 20 % higher (TL 0.50: -2.389
    against -3.030). The sharp drop (more than :data:`DROP` times the drop before it) keeps the
    check to where a branch changes: along one branch, costs change smoothly and no solve is
    spent."""
    solver = _solver(line)
    behind = behind or {}
    steps = sorted(behind) + sorted(refined)
    found: dict[float, Gait] = {}

    def lowest(step: float) -> Gait | None:
        return _lowest(refined[step]) if step in refined else found.get(step)

    def lowest_cost(step: float) -> float | None:
        gait = lowest(step)
        return gait.cost if gait is not None else behind.get(step)

    for k in range(len(steps) - 1, 0, -1):
        here, back = lowest(steps[k]), lowest_cost(steps[k - 1])
        if here is None or here.warm is None:
            continue
        earlier = lowest_cost(steps[k - 2]) if k >= 2 else None
        if back is not None and not _dropped(back, here.cost, earlier):
            continue
        spec = _spec_of(line, steps[k - 1])
        gait = solver.continue_from(spec, here, tolerance, engine="casadi")
        if gait is None or not gait.verified or (back is not None and not _lower(gait.cost, back)):
            continue
        gait.verification["continued_back_from"] = steps[k]
        if steps[k - 1] in refined:
            point = refined[steps[k - 1]]
            # the point's first solve on the default mesh is still the sweep's pass
            gait.verification["first_mesh_error"] = point[0].verification.get("first_mesh_error")
            point.insert(0, gait)
        else:
            found[steps[k - 1]] = gait
    return found


def add_branch(kept: list[Gait], gait: Gait) -> list[Gait]:
    """A point's stored branches (``kept``, from :func:`keep_branches`) with a lower ``gait``
    found later (by the next segment's :func:`extend_back`); the dropped-branch count carries
    over to the new first branch."""
    dropped = 0
    if kept:
        dropped = int(kept[0].verification.pop("dropped_branches", 0) or 0)
        first = kept[0].verification.get("first_mesh_error")
        gait.verification.setdefault("first_mesh_error", first)
    out = keep_branches([gait, *kept])  # counts the branches it merges away now
    out[0].verification["dropped_branches"] += dropped
    return out


def _dropped(back: float, here: float, earlier: float | None) -> bool:
    """Whether the cost falls from ``back`` to ``here`` by more than DROP times its fall from
    ``earlier`` to ``back`` (a rise counts as no fall), and by more than :func:`_lower` asks."""
    before = max(0.0, earlier - back) if earlier is not None else 0.0
    return _lower(here, back) and back - here > DROP * before


def _lower(cost: float, than: float) -> bool:
    """Lower by more than 0.1 % of the cost: a branch of its own, not the same optimum solved
    on another mesh. Relative, because the study's costs span 0.01 (Bolt's effort) to 55."""
    return than - cost > 1e-3 * abs(than)


def _lowest(gaits: list[Gait]) -> Gait | None:
    verified = [g for g in gaits if g.verified]
    return min(verified, key=lambda g: g.cost) if verified else None


def _lowest_cost(gaits) -> float | None:
    best = _lowest(list(gaits))
    return None if best is None else best.cost


def keep_branches(gaits: list[Gait]) -> list[Gait]:
    """A point's stored branches: its distinct verified optima; else its best unverified gait.

    Each dropped gait is an optimum that did not survive refinement (or a duplicate after it);
    the first kept branch records how many (``verification["dropped_branches"]``)."""
    verified = _distinct([g for g in gaits if g.verified])
    kept = verified or (_distinct(gaits) or gaits)[:1]
    kept[0].verification["dropped_branches"] = len(gaits) - len(kept)
    return kept


def _segments(line: Line, size: int) -> list[Line]:
    """A line cut into runs of about ``size`` step lengths, each a continuation path of its own.

    Why: one long line is one long job; segments keep every worker busy to the end, for the
    price of one cold start per segment."""
    steps = line.step_lengths
    n = max(1, round(len(steps) / max(1, size)))
    return [
        replace(line, step_lengths=tuple(float(x) for x in chunk))
        for chunk in np.array_split(steps, n)
    ]


def _distinct(gaits: list[Gait]) -> list[Gait]:
    """Distinct local optima of one point, lowest cost first (same T and cost = same optimum)."""
    solved = sorted((g for g in gaits if g.success), key=lambda g: g.cost)
    kept: list[Gait] = []
    for g in solved:
        if not any(
            abs(g.step_time - k.step_time) < 1e-3
            and abs(g.cost - k.cost) <= 1e-4 * (1 + abs(k.cost))
            for k in kept
        ):
            kept.append(g)
    return kept


def _by_point(runs: list[list[Gait]]) -> dict[float, list[Gait]]:
    points: dict[float, list[Gait]] = defaultdict(list)
    for run in runs:
        for gait in run:
            points[gait.step_length].append(gait)
    return points


def _report(
    store, grid: Grid, skipped: int, seconds: float, path, unstored: list[str] | None = None
) -> SweepReport:
    from gaitopt.library import point_flag, point_key  # a stride's step answers for its stride

    counts: dict[str, dict[str, int]] = {"success": {}, "verified": {}}
    n_gaits = n_verified_gaits = n_dropped = 0
    for line in grid.lines():
        name = _spec_of(line, line.step_lengths[0]).cost_name  # a cost mix is a dict
        for s in line.step_lengths:
            entries = store.query(point=point_key(_spec_of(line, s)))
            n_gaits += len(entries)
            n_verified_gaits += sum(point_flag(e.summary, "verified") for e in entries)
            n_dropped += sum(int(e.summary.get("dropped_branches") or 0) for e in entries)
            for kind in counts:
                ok = any(point_flag(e.summary, kind) for e in entries)
                counts[kind][name] = counts[kind].get(name, 0) + ok
    return SweepReport(
        n_total=len(grid),
        n_verified=sum(counts["verified"].values()),
        n_verified_by_cost=counts["verified"],
        n_success=sum(counts["success"].values()),
        n_success_by_cost=counts["success"],
        n_gaits=n_gaits,
        n_verified_gaits=n_verified_gaits,
        n_dropped=n_dropped,
        n_skipped=skipped,
        wall_seconds=seconds,
        library=str(Path(path)),
        n_unstored=len(unstored or ()),
        store_error=(unstored or [None])[0],
    )


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, enabled: bool):
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, unit="gait", desc="sweep", smoothing=0.1)


# --- command line ------------------------------------------------------------------------------
def _floats(text: str, name: str = "value") -> tuple[float, ...]:
    """``"0.1:0.9:0.01"`` (start:stop:step, inclusive) or ``"0.3,0.5"``."""
    return inputs.number_list(text, name)


def _pair(text: str, name: str = "MIN,MAX") -> tuple[float, float]:
    return inputs.pair(text, name)


def position_overrides(items: list[str]) -> dict[str, tuple[float, float]]:
    """``["hip_b=-1,1", ...]`` as {name: (lo, hi)}."""
    out = {}
    for item in items:
        name, pair = inputs.assignment(item, "--position-bound")
        out[name] = inputs.pair(pair, f"--position-bound {name}")
    return out


def cost_choice(text: str) -> str | dict[str, float]:
    """A cost name, or a mix ``"effort+laban-light*2"`` (``name*weight`` terms joined by ``+``,
    as :attr:`GaitSpec.cost_name` prints them) as {name: weight}."""
    if "+" not in text and "*" not in text:
        return text.strip()
    out = {}
    for term in text.split("+"):
        name, sep, weight = term.partition("*")
        try:
            out[name.strip()] = float(weight) if sep else 1.0
        except ValueError:
            raise ValueError(
                f"cost mix {text!r}: weight of {name.strip()!r} is not a number"
            ) from None
    return out


def validate_grid(grid: Grid) -> None:
    """Every axis of ``grid`` in range, before a file is touched (raises ``InputError``)."""
    from gaitopt.transcription import SCHEMES

    inputs.choice(grid.scheme, "scheme", SCHEMES)
    if grid.intervals is not None:
        inputs.integer(grid.intervals, "intervals", inputs.INTERVALS)
    inputs.integer(grid.degree, "degree", inputs.DEGREES)
    if not grid.step_length:
        raise inputs.InputError("step_length: a sweep needs at least one step length")
    for name in ("friction", "torque_limit", "velocity_limit"):
        for value in getattr(grid, name):
            if value is not None:
                inputs.positive(value, name)
    for window in grid.step_time:
        if window is not None:
            inputs.step_time(window, "step_time")
    for turning in grid.turning:  # a robot that cannot turn is refused with the first spec
        inputs.number(turning, "turning")


def grid_from_args(args) -> Grid:
    robot_parameters = {}
    for item in args.param:
        name, values = inputs.assignment(item, "--param")
        robot_parameters[name] = _floats(values, f"--param {name}")
    return Grid(
        robot=args.robot,
        step_length=inputs.positive_list(args.step_length, "--step-length"),
        cost=tuple(cost_choice(c) for c in args.cost.split(",")),
        friction=inputs.positive_list(args.friction, "--friction") if args.friction else (None,),
        torque_limit=(
            inputs.positive_list(args.torque_limit, "--torque-limit")
            if args.torque_limit
            else (None,)
        ),
        step_time=tuple(args.step_time) if args.step_time else (None,),
        velocity_limit=(
            inputs.positive_list(args.velocity_limit, "--velocity-limit")
            if args.velocity_limit
            else (None,)
        ),
        position_bounds=(position_overrides(args.position_bound) or None,),
        robot_parameters=robot_parameters,
        step_width=_floats(args.step_width) if args.step_width else (0.0,),
        turning=_floats(args.turning, "--turning") if args.turning else (0.0,),
        scheme=args.scheme,
        intervals=args.intervals,
        degree=args.degree,
        impact_validity=args.impact_validity,
    )


def summary_table(library: str | os.PathLike) -> str:
    """Per cost: points, verified points ("solved": solved *and* verified), gaits stored, verified
    gaits, and the range of step times of the verified gaits, as text."""
    from gaitopt.library import Library, point_flag

    rows: dict[str, dict[str, Any]] = {}
    for e in Library(library, create=False).query():
        if (e.summary.get("stride") or {}).get("step") == "B":
            continue  # a stride counts once, by its step A
        r = rows.setdefault(e.spec.cost_name, {"points": set(), "solved": set(), "n": 0, "T": []})
        r["points"].add(e.point)
        r["n"] += 1
        if point_flag(e.summary, "success") and point_flag(e.summary, "verified"):
            r["solved"].add(e.point)
            r["T"].append(e.summary["step_time"])
    head = f"{'cost':<16}{'points':>8}{'solved':>8}{'gaits':>8}{'verified':>10}   step time (s)"
    lines = [head]
    for name, r in sorted(rows.items()):
        span = f"{min(r['T']):.2f} .. {max(r['T']):.2f}" if r["T"] else "-"
        lines.append(
            f"{name:<16}{len(r['points']):>8}{len(r['solved']):>8}{r['n']:>8}"
            f"{len(r['T']):>10}   {span}"
        )
    lines.append("solved = solved and verified at the tolerance asked (gaitopt.verify.Tolerance)")
    return "\n".join(lines)


def heat_map(library: str | os.PathLike, path: str | os.PathLike, metric: str = "step_time"):
    """A step length × cost map of the lowest-cost branch's ``metric`` (blank: infeasible)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gaitopt.library import Library

    best: dict[tuple[str, float], tuple[float, float]] = {}
    for e in Library(library, create=False).query(success=True):
        if (e.summary.get("stride") or {}).get("step") == "B":
            continue  # a stride is shown by its step A
        key = (e.spec.cost_name, round(e.spec.step_length, 6))
        value = e.summary.get(metric, e.metrics.get(metric))
        if key not in best or e.summary["cost"] < best[key][0]:
            best[key] = (e.summary["cost"], value)
    costs = sorted({k[0] for k in best})
    steps = sorted({k[1] for k in best})
    grid = np.full((len(costs), len(steps)), np.nan)
    for (c, s), (_, value) in best.items():
        grid[costs.index(c), steps.index(s)] = value
    fig, ax = plt.subplots(figsize=(10, 1.2 + 0.5 * len(costs)))
    mesh = ax.pcolormesh(steps, range(len(costs)), grid, shading="nearest", cmap="viridis")
    ax.set_yticks(range(len(costs)), costs)
    ax.set_xlabel("step length TL (m)")
    fig.colorbar(mesh, ax=ax, label=metric)
    ax.set_title(f"{metric} of the lowest-cost gait per point")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def cmd_sweep(args) -> int:
    import json

    if args.heat_map:
        inputs.output_file(args.heat_map, "--heat-map", allowed=_figure_formats())
    grid = grid_from_args(args)
    # `kill` (SIGTERM) ends a sweep as Ctrl-C does: workers stopped, a summary of what was kept.
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _interrupt) if main else None
    try:
        report = sweep(
            grid,
            args.library,
            executor=args.executor,
            workers=args.workers,
            scheduler=args.scheduler,
            tolerance=args.tolerance,
            refine=not args.no_refine,
            progress=not args.json,
        )
    except SweepInterrupted as stop:
        r = stop.report
        print(
            f"\ngaitopt sweep: interrupted; kept {r.n_gaits} gaits ({r.n_verified}/{r.n_total} "
            f"points solved and verified) in {r.library}; run the same command again to resume",
            file=sys.stderr,
        )
        return 130
    finally:
        if main:
            signal.signal(signal.SIGTERM, previous)
    if args.heat_map:
        heat_map(args.library, args.heat_map)
    if args.json:
        print(json.dumps(report.to_dict()))
    else:
        print(summary_table(args.library))
        print(
            f"{report.n_verified}/{report.n_total} points solved and verified "
            f"({report.n_success} converged), {report.n_verified_gaits} verified gaits of "
            f"{report.n_gaits} stored, {report.n_dropped} dropped as mesh artifacts, "
            f"{report.wall_seconds:.1f} s -> {report.library}"
        )
    if report.n_unstored:
        print(
            f"gaitopt sweep: error: {report.n_unstored} solved gaits could not be stored "
            f"({report.store_error}); the other gaits are kept",
            file=sys.stderr,
        )
        return 1
    return 0


def _figure_formats() -> list[str]:
    """The file suffixes matplotlib can write (a heat map's name is checked before the sweep)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return [f".{ext}" for ext in FigureCanvasBase.get_supported_filetypes()]


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def register_cli(sub) -> None:
    from gaitopt.transcription import SCHEMES

    arg = inputs.arg
    p = sub.add_parser("sweep", help="solve a grid of gaits into a library (resumable)")
    p.add_argument("--robot", default="compass")
    p.add_argument("--step-length", default="0.1:0.9:0.01", help="START:STOP:STEP or a,b,c")
    p.add_argument(
        "--cost",
        default=",".join(STUDY_COSTS),
        help="comma-separated cost names or mixes, e.g. effort,effort+laban-sustained*2",
    )
    p.add_argument("--friction", default=None, help="values to sweep (range or list)")
    p.add_argument("--torque-limit", default=None, help="values to sweep (range or list)")
    p.add_argument("--step-width", default=None, help="step widths to sweep, m (3D robots)")
    p.add_argument(
        "--turning", default=None, help="heading changes per step to sweep, rad (free-flyers)"
    )
    p.add_argument("--velocity-limit", default=None, help="joint velocity limits to sweep")
    p.add_argument(
        "--position-bound",
        action="append",
        default=[],
        metavar="NAME=MIN,MAX",
        help="override a coordinate's position bounds (repeat for several)",
    )
    p.add_argument(
        "--step-time",
        action="append",
        default=[],
        type=arg(inputs.step_time, "--step-time"),
        metavar="MIN,MAX",
        help="step-time bounds to sweep (repeat for several)",
    )
    p.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUES", help="robot parameter"
    )
    p.add_argument("--scheme", default="lgr", choices=list(SCHEMES))
    p.add_argument(
        "--intervals", type=arg(inputs.integer, "--intervals", inputs.INTERVALS), default=None
    )
    p.add_argument("--degree", type=arg(inputs.integer, "--degree", inputs.DEGREES), default=4)
    p.add_argument("--impact-validity", action="store_true")
    p.add_argument("--library", default="gaits.sqlite", help="library file (created or resumed)")
    p.add_argument("--executor", default="local", choices=["local", "serial", "dask"])
    p.add_argument("--workers", type=arg(inputs.integer, "--workers", inputs.WORKERS), default=None)
    p.add_argument(
        "--scheduler", default=None, help="Dask scheduler address (with --executor dask)"
    )
    from gaitopt.cli import add_verification_arguments

    add_verification_arguments(p)
    p.add_argument("--heat-map", default=None, help="write a TL x cost map (PNG)")
    p.add_argument("--json", action="store_true", help="end with one JSON object")
    p.set_defaults(func=cmd_sweep)
