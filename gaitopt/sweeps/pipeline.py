"""Sweeps: a grid of gait problems solved by continuation, multi-start, in parallel, into a library.

How a sweep runs, and why:

1. The grid is cut into *lines*: all points that differ only in step length, and lines into
   pass segments of ~20 step lengths. Along a pass segment each solution warm-starts the next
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
   sweep is coarse, its mesh refined until it is. By default (``schedule="serial"``) a refined
   line is one chain, as sweeps were before ``segments``: its first point refined cold, each next
   one continued on its neighbour's refined mesh, lower branches followed back pass segment by
   pass segment; lines run side by side. With ``schedule="segments"`` a refined line is cut
   (more finely the more workers) into segments that start on their own — the line's first
   point refined cold, the others' anchors at its verified resolution — refined down and up
   from their anchors, then reconciled where they meet (:mod:`gaitopt.sweeps.schedule`). Why
   ``serial`` is the default: its library is the same, gait for gait, on any number of workers;
   a segments library holds the same optima verified on meshes that depend on the worker count
   it was cut for.
   A line is stored once it is reconciled. A restarted sweep skips the lines
   its library already holds whole, and never stores a point twice.

Work runs on local processes by default, on a Dask cluster with ``executor="dask"``, or in-process
with ``executor="serial"``. Only the main process writes the library. Each task's duration and
dependencies are written beside the library (:func:`gaitopt.sweeps.taskgraph.tasks_path`).
"""

from __future__ import annotations

import os
import signal
import time
from dataclasses import replace

from gaitopt import inputs
from gaitopt.lifetime import Interrupted
from gaitopt.results.verify import DEFAULT_TOLERANCE, Tolerance
from gaitopt.solving.solver import as_tolerance
from gaitopt.sweeps.cluster import Watch, lost_worker_error
from gaitopt.sweeps.executors import make_executor
from gaitopt.sweeps.grid import Grid, Line, segments, validate_grid
from gaitopt.sweeps.report import SweepReport, progress_bar, sweep_report
from gaitopt.sweeps.schedule import SCHEDULES, Schedule, TaskRunner, cut, line_cuts
from gaitopt.sweeps.taskgraph import TaskGraph, critical_path, tasks_path
from gaitopt.sweeps.tasks import default_starts, spec_of
from gaitopt.sweeps.writer import open_library, without_derived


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
    parallelism: int | None = None,
    budget: float | None = None,
    verbose: bool = False,
    schedule: str = "serial",
) -> SweepReport:
    """Solve every point of ``grid`` into the library file ``library`` (see the module docstring).

    Work is pipelined: a point's passes, its line's seed and anchors, the segments' chains and
    their reconciliation each start as soon as what they need is back, while other lines are
    still being solved. A kill loses only the lines in flight (on an error or Ctrl-C their
    finished points are stored all the same). Every kept gait is verified against ``tolerance``
    (default :data:`gaitopt.results.verify.DEFAULT_TOLERANCE`, or a state tolerance) and, unless
    ``refine=False``, its mesh refined until it meets it; branches are compared after
    refinement and those that do not survive it are dropped (see
    :func:`gaitopt.sweeps.branches.finish_segment`). ``segment``: step lengths per pass
    segment. ``schedule``: ``"serial"`` (default) refines each line as one chain, whatever the
    number of workers (lines run side by side), and gives the optima sweeps gave before;
    ``"segments"`` cuts refined lines into segments refined side by side, for a shorter critical
    path, reaching the same optima on meshes that depend on the worker count it is cut for
    (:mod:`gaitopt.sweeps.schedule`). ``parallelism``: with ``"segments"``, the number of
    workers the refined lines are cut for (default: the workers the sweep runs on; see
    :func:`gaitopt.sweeps.schedule.segment_count`).
    ``budget``: an optional wall-clock cap (s) on each gait's refinement, on top of its rounds
    and mesh sizes (:class:`gaitopt.solving.mesh.Budget`).
    ``progress`` shows a bar that advances with every solve; ``verbose`` prints a line per
    stored point (:mod:`gaitopt.sweeps.progress`)."""
    start = time.perf_counter()
    validate_grid(grid)
    tolerance = DEFAULT_TOLERANCE if tolerance is None else as_tolerance(tolerance)
    executor = inputs.choice(executor, "executor", ("local", "serial", "dask"))
    schedule = inputs.choice(schedule, "schedule", SCHEDULES)
    if workers is not None:
        workers = inputs.integer(workers, "workers", inputs.WORKERS)
    if parallelism is not None:
        parallelism = inputs.integer(parallelism, "parallelism", inputs.WORKERS)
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
        notes: list[str] = []
        asked = workers or (1 if executor == "serial" else os.cpu_count() or 1)
        width = _width(todo, starts, segment, parallelism or asked, schedule)
        if executor != "serial" and not scheduler and asked > width:
            notes.append(
                f"--workers {asked}: this sweep has at most {width} tasks at a time, so it "
                f"runs on {width} workers"
            )
            asked = width
        unstored: list[str] = []
        facts = {"executor": executor, "workers": asked, "notes": notes, "schedule": schedule}
        try:
            pool = make_executor(executor, asked if executor != "serial" else None, scheduler)
            facts["workers"] = _pool_width(pool, asked)
            plan = parallelism or facts["workers"]
            watching = (progress, verbose, executor)
            graph = _run(pool, store, todo, starts, watching, (tolerance, refine), unstored,
                         (segment, plan), facts)  # fmt: skip
        except KeyboardInterrupt as stop:
            report = sweep_report(
                store, grid, skipped, time.perf_counter() - start, library, unstored
            )
            _add_facts(report, getattr(stop, "graph", None), facts, library)
            report.interrupted = True
            raise SweepInterrupted(report, getattr(stop, "signum", signal.SIGINT)) from None
        report = sweep_report(store, grid, skipped, time.perf_counter() - start, library, unstored)
        _add_facts(report, graph, facts, library)
        return report


def _width(lines: list[Line], starts, segment: int, workers: int, schedule: str) -> int:
    """The most tasks this sweep can have running at once: its passes and stride runs (all
    ready at the start), or its refinement pieces (an anchor and two chains per segment),
    whichever are more."""
    counts = line_cuts(lines, workers, schedule)
    passes = sum(len(segments(line, segment)) * len(starts) for line in lines if not line.turning)
    strides = sum(c for line, c in zip(lines, counts, strict=True) if line.turning)
    pieces = sum(
        1 + bool(part.down) + bool(part.up)
        for line, c in zip(lines, counts, strict=True)
        if not (line.turning or line.plain)
        for part in cut(line.step_lengths, c)
    )
    return max(1, passes + strides, pieces)


def _pool_width(pool, asked: int) -> int:
    """How many workers the pool has: a Dask cluster's thread count, else the workers asked."""
    client = getattr(pool, "client", None)
    if client is None:
        return asked
    return max(1, sum(client.nthreads().values()))


def _run(pool, store, lines, starts, watching, checking, unstored, cutting, facts):
    """The schedule on ``pool``; on Ctrl-C the queued work is dropped and the workers stopped.
    Returns the task graph (also written beside the library, however the sweep ends)."""
    bar = progress_bar(sum(len(line.step_lengths) for line in lines), *watching)
    runner = TaskRunner(bar.watch(pool))
    runner.save_to = tasks_path(store.path)
    runner.graph.meta.update(_meta(facts, runner))
    schedule = Schedule(runner, store, starts, checking, bar, unstored, facts["schedule"])
    watch = Watch.of(pool)
    segment, plan = cutting
    try:
        for line, count in zip(lines, line_cuts(lines, plan, facts["schedule"]), strict=True):
            schedule.add(line, segment, count)
        runner.run(on_error=lambda future, exc: _lost(runner, watch, future, exc))
    except KeyboardInterrupt as stop:  # stop the workers first: they would compete with the
        pool.abort()  # storing; what is held is stored without style descriptors
        without_derived(store)
        stop.graph = runner.graph
        raise
    finally:  # an error or Ctrl-C: the points finished so far are stored all the same
        runner.drain()
        schedule.store_held()
        watch.stop()
        watch.account(runner)
        facts["lost_workers"] = sorted(watch.lost)
        pool.close()
        bar.close()
        runner.graph.meta.update(_meta(facts, runner))
        runner.graph.write(tasks_path(store.path))
    return runner.graph


def _lost(runner: TaskRunner, watch, future, exc: BaseException) -> bool:
    """A task whose worker died under it too often for Dask to retry it: run it again."""
    if not lost_worker_error(exc):
        return False
    watch.note_failure(runner.jobs[future].record.id)
    runner.resubmit(future)
    return True


def _meta(facts: dict, runner: TaskRunner) -> dict:
    return {
        "executor": facts["executor"],
        "workers": facts["workers"],
        "schedule": facts["schedule"],
        "wall_seconds": runner.clock(),
        "lost_workers": facts.get("lost_workers", []),
    }


def _add_facts(report: SweepReport, graph, facts: dict, library) -> None:
    """What parallelism bought: work, critical path and workers, from the task graph."""
    report.workers = facts["workers"]
    report.schedule = facts["schedule"]
    report.notes = list(facts["notes"])
    if graph is None:
        return
    report.work_seconds = graph.work_seconds
    report.critical_path_seconds = graph.critical_path_seconds
    report.n_tasks = len(graph.tasks)
    report.tasks_file = str(tasks_path(library))
    report.lost_workers = list(facts.get("lost_workers", []))
    report.resubmitted = sum(t.attempts - 1 for t in graph.tasks)
    note = schedule_note(report.schedule, report.workers, graph)
    if note:
        report.notes.append(note)
    if report.lost_workers:
        report.notes.append(
            f"{len(report.lost_workers)} Dask worker(s) lost during the sweep "
            f"({', '.join(report.lost_workers)}): {report.resubmitted} of its tasks were run "
            "again on the others; every gait is stored once"
        )


#: A critical path this many times the work per worker bounded the sweep's wall time.
BOUND_BY_CHAIN = 1.5


def schedule_note(schedule: str, workers: int, graph: TaskGraph) -> str | None:
    """A note for a serial sweep whose longest line, not its workers, bounded its wall time: its
    critical path runs through a line's chain of continuations ("up" tasks) and is more than
    :data:`BOUND_BY_CHAIN` times the work per worker.

    Why: ``serial`` is the default (its library is the same on any number of workers), so a
    sweep run on a cluster with it refines each line on one worker at a time; the note says
    what ``--schedule segments`` is for, where it would help (not for a sweep of single points,
    whose critical path is one solve)."""
    work = graph.work_seconds
    if schedule != "serial" or workers <= 1 or work <= 0.0:
        return None
    seconds, chain = critical_path(graph.tasks)
    kinds = {graph.tasks[i].kind for i in chain}
    if "up" not in kinds or seconds <= BOUND_BY_CHAIN * work / workers:
        return None
    return (
        f"the serial schedule refines each line as one chain: its longest took {seconds:.0f} s "
        f"of the {work:.0f} s of work on {workers} workers; --schedule segments cuts lines so "
        "that more workers finish sooner (docs/scaleout.md)"
    )


class SweepInterrupted(Interrupted):
    """Ctrl-C or SIGTERM during a sweep: every gait stored so far is kept; ``report`` says how
    many, ``signum`` which signal it was."""

    def __init__(self, report: SweepReport, signum: int = signal.SIGINT) -> None:
        super().__init__(signum)
        self.report = report


def _line_done(store, line: Line) -> bool:
    return all(store.has(spec_of(line, s)) for s in line.step_lengths)
