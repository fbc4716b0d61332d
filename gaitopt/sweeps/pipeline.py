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
4. Every kept gait is verified (forward simulation, see :mod:`gaitopt.results.verify`) and, unless the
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

import os
import signal
import time
from collections import defaultdict
from dataclasses import replace

from gaitopt import inputs
from gaitopt.lifetime import Interrupted
from gaitopt.results.gait import Gait
from gaitopt.results.verify import DEFAULT_TOLERANCE, Tolerance
from gaitopt.solving.solver import as_tolerance
from gaitopt.sweeps.branches import (
    add_branch,
    by_point,
    distinct,
    finish_segment,
    follow_back,
    lowest_cost,
)
from gaitopt.sweeps.executors import make_executor
from gaitopt.sweeps.grid import Grid, Line, segments, validate_grid
from gaitopt.sweeps.report import SweepReport, progress_bar, sweep_report
from gaitopt.sweeps.strides import solve_line
from gaitopt.sweeps.tasks import default_starts, run_pass, spec_of
from gaitopt.sweeps.writer import open_library, store_line, store_segment, without_derived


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
    budget: float | None = None,
    verbose: bool = False,
) -> SweepReport:
    """Solve every point of ``grid`` into the library file ``library`` (see the module docstring).

    Work is pipelined per segment of a line: as soon as every start of a segment is back, its
    points are deduplicated, retried if unsolved, verified and written, while other segments are
    still being solved. A kill loses only the segments in flight (a finished segment is held
    until the next one on its line has been followed back into it, and stored on an error or
    Ctrl-C). Every kept
    gait is verified against ``tolerance`` (default :data:`gaitopt.results.verify.DEFAULT_TOLERANCE`, or
    a state tolerance) and, unless ``refine=False``, its mesh refined until it meets it; branches
    are compared after refinement and those that do not survive it are dropped (see
    :func:`finish_segment`). ``budget``: an optional wall-clock cap (s) on each gait's
    refinement, on top of its rounds and mesh sizes (:class:`gaitopt.solving.mesh.Budget`).
    ``progress`` shows a bar that advances with every solve; ``verbose`` prints a line per stored
    point (:mod:`gaitopt.sweeps.progress`)."""
    start = time.perf_counter()
    validate_grid(grid)
    tolerance = DEFAULT_TOLERANCE if tolerance is None else as_tolerance(tolerance)
    executor = inputs.choice(executor, "executor", ("local", "serial", "dask"))
    if workers is not None:
        workers = inputs.integer(workers, "workers", inputs.WORKERS)
    if budget is not None:
        budget = inputs.positive(budget, "budget")
    lines = [replace(line, plain=not refine, budget=budget) for line in grid.lines()]
    for line in lines:  # every request is checked before a file is touched or a solve is run
        for step_length in line.step_lengths:
            spec_of(line, step_length)
    with open_library(library) as store:  # closed however the sweep ends
        store.check_writable()  # a library that cannot be written fails now, not after solves
        starts = starts or default_starts(grid)
        todo = [line for line in lines if not _line_done(store, line)]
        skipped = len(grid) - len(todo) * len(grid.step_length)
        parts = [part for line in todo for part in segments(line, segment)]
        unstored: list[str] = []
        try:
            pool = make_executor(executor, workers, scheduler)
            watching = (progress, verbose, executor)
            _run(pool, store, parts, starts, watching, (tolerance, refine), unstored)
        except KeyboardInterrupt as stop:
            report = sweep_report(
                store, grid, skipped, time.perf_counter() - start, library, unstored
            )
            report.interrupted = True
            raise SweepInterrupted(report, getattr(stop, "signum", signal.SIGINT)) from None
        return sweep_report(store, grid, skipped, time.perf_counter() - start, library, unstored)


def _run(pool, store, parts, starts, watching: tuple, checking: tuple, unstored: list[str]) -> None:
    """The pipeline on ``pool``; on Ctrl-C the queued work is dropped and the workers stopped."""
    bar = progress_bar(sum(len(p.step_lengths) for p in parts), *watching)
    try:
        _pipeline(bar.watch(pool), store, parts, starts, bar, checking, unstored)
    except KeyboardInterrupt:
        pool.abort()
        raise
    finally:
        pool.close()
        bar.close()


class SweepInterrupted(Interrupted):
    """Ctrl-C or SIGTERM during a sweep: every gait stored so far is kept; ``report`` says how
    many, ``signum`` which signal it was."""

    def __init__(self, report: SweepReport, signum: int = signal.SIGINT) -> None:
        super().__init__(signum)
        self.report = report


def _line_done(store, line: Line) -> bool:
    return all(store.has(spec_of(line, s)) for s in line.step_lengths)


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
            store_segment(store, parts[prev], held.pop(prev), bar, unstored)
        if i not in after:
            store_segment(store, parts[i], held.pop(i), bar, unstored)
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
                    store_line(store, parts[i], future.result(), unstored, bar)
                elif kind == "pass":
                    runs[i].append(future.result())
                    if len(runs[i]) == len(starts):
                        ready[i] = {
                            s: distinct(g) or [g[0]] for s, g in by_point(runs.pop(i)).items()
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
    except KeyboardInterrupt:  # stop the workers first: they would compete with the storing
        pool.abort()
        without_derived(store)
        raise
    finally:  # an error or Ctrl-C: the finished segments still held are stored all the same
        for i, points in held.items():
            store_segment(store, parts[i], points, bar, unstored)


def _lowest_costs(points: dict[float, list[Gait]]) -> dict[float, float | None]:
    return {step: lowest_cost(gaits) for step, gaits in points.items()}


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
