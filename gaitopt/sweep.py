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
4. Every kept gait is verified (forward simulation, see :mod:`gaitopt.verify`) and written to the
   library as soon as its segment is finished. A restarted sweep skips the lines its library
   already holds whole, and never stores a point twice.

Work runs on local processes by default, on a Dask cluster with ``executor="dask"``, or in-process
with ``executor="serial"``. Only the main process writes the library.
"""

from __future__ import annotations

import itertools
import os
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

from gaitopt.gait import Gait, GaitSpec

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
    cost: tuple[str, ...] = STUDY_COSTS
    friction: tuple[float | None, ...] = (None,)
    torque_limit: tuple[float | None, ...] = (None,)
    step_time: tuple[tuple[float, float] | None, ...] = (None,)
    velocity_limit: tuple[float | None, ...] = (None,)
    #: Position-bound overrides by coordinate name, e.g. ({"hip_b": (-1.0, 1.0)}, None).
    position_bounds: tuple[dict[str, tuple[float, float]] | None, ...] = (None,)
    robot_parameters: dict[str, tuple[float, ...]] = field(default_factory=dict)
    #: Lateral distances between footprints (m), for 3D robots.
    step_width: tuple[float, ...] = (0.0,)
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
            for cost, mu, torque, step_time, velocity, positions, width in itertools.product(
                self.cost,
                self.friction,
                self.torque_limit,
                self.step_time,
                self.velocity_limit,
                self.position_bounds,
                self.step_width,
            ):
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
                )


@dataclass(frozen=True)
class Line:
    """Grid points that differ only in step length: one continuation path."""

    robot: str
    robot_parameters: dict[str, float]
    structure: tuple[str, int | None, int, bool]
    solve: dict[str, Any]
    step_lengths: tuple[float, ...]

    @property
    def group(self) -> tuple:
        """Lines of a group share one built problem."""
        return (self.robot, tuple(sorted(self.robot_parameters.items())), self.structure)


# --- worker side: one solver per group and process ---------------------------------------------
_SOLVERS: dict[tuple, Any] = {}


def _solver(line: Line, intervals: int | None = None):
    """This process's solver for the line's group (and resolution, when refining)."""
    from gaitopt.problem import GaitProblem
    from gaitopt.robot import load_robot
    from gaitopt.solver import GaitSolver

    key = (line.group, intervals)
    if key not in _SOLVERS:
        scheme, default_intervals, degree, impact_validity = line.structure
        if intervals is None:
            robot = load_robot(line.robot, **line.robot_parameters)
        else:
            robot = _solver(line).problem.robot
        problem = GaitProblem(
            robot, scheme, intervals or default_intervals, degree, impact_validity=impact_validity
        )
        _SOLVERS[key] = GaitSolver(problem)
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
            gait = solver.solve_spec(spec, guess=previous, verify=False)
        if gait is None or not gait.success:
            gait = solver.solve_spec(spec, step_time_guess=step_time_guess, verify=False)
        previous = gait
        out.append(_strip(gait))
    return out


def retry_point(line: Line, spec: GaitSpec, neighbours: list[Gait]) -> Gait:
    """Try each neighbour (nearest first) as a guess; the last failure if none works."""
    solver = _solver(line)
    gait = None
    for neighbour in neighbours:
        gait = solver.solve_spec(spec, guess=neighbour, verify=False)
        if gait.success:
            break
    return _strip(gait)


def verify_many(line: Line, gaits: list[Gait], refine_to: float | None = None) -> list[Gait]:
    """Verify each gait; with ``refine_to``, refine the mesh of those whose error is larger."""
    from gaitopt.solver import refine
    from gaitopt.verify import verify_gait

    solver = _solver(line)
    out = []
    for gait in gaits:
        gait.verification = verify_gait(
            gait, solver.problem.robot, solver.problem.clearance_height, engine="casadi"
        )
        if refine_to is not None:
            gait = _strip(
                refine(
                    gait,
                    solver.problem.robot,
                    refine_to,
                    solver_for=lambda n, line=line: _solver(line, n),
                    engine="casadi",
                )
            )
        out.append(gait)
    return out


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


class _Local:
    def __init__(self, workers: int | None) -> None:
        self.pool = ProcessPoolExecutor(max_workers=workers or os.cpu_count())

    def submit(self, fn, *args) -> Future:
        return self.pool.submit(fn, *args)

    def as_completed(self, futures: Iterable) -> Iterator:
        return futures_as_completed(list(futures))

    def wait_any(self, futures: list) -> list:
        return list(futures_wait(futures, return_when=FIRST_COMPLETED).done)

    def close(self) -> None:
        self.pool.shutdown()


class _Dask:
    """A Dask ``distributed`` cluster: tasks go to its workers, results come back here."""

    def __init__(self, scheduler: str | None, workers: int | None) -> None:
        from distributed import Client, LocalCluster

        if scheduler:
            self.cluster, self.client = None, Client(scheduler)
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
    n_total: int
    n_success: int
    n_success_by_cost: dict[str, int]
    n_gaits: int
    n_skipped: int
    wall_seconds: float
    library: str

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
    refine_to: float | None = None,
    progress: bool = False,
) -> SweepReport:
    """Solve every point of ``grid`` into the library file ``library`` (see the module docstring).

    Work is pipelined per segment of a line: as soon as every start of a segment is back, its
    points are deduplicated, retried if unsolved, verified and written, while other segments are
    still being solved. A kill loses only the segments in flight. ``refine_to`` refines the mesh
    of every kept gait whose verified state error is larger (slow steps need it; it costs)."""
    from gaitopt.library import Library

    start = time.perf_counter()
    lines = list(grid.lines())
    for line in lines:  # every request is checked before a file is touched or a solve is run
        for step_length in line.step_lengths:
            _spec_of(line, step_length)
    store = Library(library, create=True)
    starts = starts or default_starts(grid)
    todo = [line for line in lines if not _line_done(store, line)]
    skipped = len(grid) - len(todo) * len(grid.step_length)
    parts = [part for line in todo for part in _segments(line, segment)]
    pool = make_executor(executor, workers, scheduler)
    bar = _progress(sum(len(p.step_lengths) for p in parts), progress)
    try:
        _pipeline(pool, store, parts, starts, bar, refine_to)
    finally:
        pool.close()
        bar.close()
    return _report(store, grid, skipped, time.perf_counter() - start, library)


def _line_done(store, line: Line) -> bool:
    return all(store.has(_spec_of(line, s)) for s in line.step_lengths)


def _spec_of(line: Line, step_length: float) -> GaitSpec:
    """The spec a point will have (to find it in the library when resuming)."""
    return _solver(line).spec(step_length, **_solve_kwargs(line))


def _pipeline(pool, store, parts: list[Line], starts, bar, refine_to: float | None) -> None:
    """Passes → (per segment, when all its passes are back) finish → store."""
    runs: dict[int, list[list[Gait]]] = defaultdict(list)
    jobs = {}
    for i, part in enumerate(parts):
        for guess, descending in starts:
            jobs[pool.submit(run_pass, part, guess, descending)] = ("pass", i)
    while jobs:
        for future in pool.wait_any(list(jobs)):
            kind, i = jobs.pop(future)
            if kind == "pass":
                runs[i].append(future.result())
                if len(runs[i]) == len(starts):
                    candidates = {s: _distinct(g) or [g[0]] for s, g in _by_point(runs[i]).items()}
                    job = pool.submit(finish_segment, parts[i], candidates, refine_to)
                    jobs[job] = ("finish", i)
            else:
                for step_length, gaits in future.result().items():
                    point = _spec_of(parts[i], step_length)
                    for branch, gait in enumerate(gaits):
                        store.add(gait, branch=branch, point=point)
                    bar.update(1)


def finish_segment(
    line: Line, candidates: dict[float, list[Gait]], refine_to: float | None = None
) -> dict[float, list[Gait]]:
    """Retry the segment's unsolved points from their nearest solved neighbours, then verify all
    (refining meshes to ``refine_to`` if given)."""
    solved = [s for s, g in candidates.items() if g[0].success]
    for s, kept in candidates.items():
        if kept[0].success or not solved:
            continue
        nearest = sorted(solved, key=lambda t: abs(t - s))[:3]
        candidates[s] = [retry_point(line, kept[0].spec, [candidates[t][0] for t in nearest])]
    return {s: verify_many(line, gaits, refine_to) for s, gaits in candidates.items()}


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


def _report(store, grid: Grid, skipped: int, seconds: float, path) -> SweepReport:
    from gaitopt.library import point_key

    by_cost: dict[str, int] = {}
    n_success = 0
    n_gaits = 0
    for line in grid.lines():
        name = line.solve["cost"]
        for s in line.step_lengths:
            entries = store.query(point=point_key(_spec_of(line, s)))
            n_gaits += len(entries)
            ok = any(e.summary.get("success") for e in entries)
            n_success += ok
            by_cost[name] = by_cost.get(name, 0) + ok
    return SweepReport(
        n_total=len(grid),
        n_success=n_success,
        n_success_by_cost=by_cost,
        n_gaits=n_gaits,
        n_skipped=skipped,
        wall_seconds=seconds,
        library=str(Path(path)),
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
def _floats(text: str) -> tuple[float, ...]:
    """``"0.1:0.9:0.01"`` (start:stop:step, inclusive) or ``"0.3,0.5"``."""
    if ":" in text:
        start, stop, step = (float(x) for x in text.split(":"))
        if step <= 0 or stop < start:
            raise ValueError(f"range {text!r} must be START:STOP:STEP with STEP > 0, STOP >= START")
        n = int(round((stop - start) / step)) + 1
        return tuple(np.round(start + step * np.arange(n), 10))
    return tuple(float(x) for x in text.split(","))


def _pair(text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(",")
    if not sep:
        raise ValueError(f"expected MIN,MAX, got {text!r}")
    return (float(lo), float(hi))


def position_overrides(items: list[str]) -> dict[str, tuple[float, float]]:
    """``["hip_b=-1,1", ...]`` as {name: (lo, hi)}."""
    out = {}
    for item in items:
        name, sep, pair = item.partition("=")
        if not sep:
            raise ValueError(f"--position-bound expects NAME=MIN,MAX, got {item!r}")
        out[name.strip()] = _pair(pair)
    return out


def grid_from_args(args) -> Grid:
    robot_parameters = {}
    for item in args.param:
        name, _, values = item.partition("=")
        robot_parameters[name.strip()] = _floats(values)
    return Grid(
        robot=args.robot,
        step_length=_floats(args.step_length),
        cost=tuple(args.cost.split(",")),
        friction=_floats(args.friction) if args.friction else (None,),
        torque_limit=_floats(args.torque_limit) if args.torque_limit else (None,),
        step_time=tuple(_pair(t) for t in args.step_time) if args.step_time else (None,),
        velocity_limit=_floats(args.velocity_limit) if args.velocity_limit else (None,),
        position_bounds=(position_overrides(args.position_bound) or None,),
        robot_parameters=robot_parameters,
        step_width=_floats(args.step_width) if args.step_width else (0.0,),
        scheme=args.scheme,
        intervals=args.intervals,
        degree=args.degree,
        impact_validity=args.impact_validity,
    )


def summary_table(library: str | os.PathLike) -> str:
    """Per cost: points, solved points, gaits, and the range of step times, as text."""
    from gaitopt.library import Library

    rows: dict[str, dict[str, Any]] = {}
    for e in Library(library, create=False).query():
        r = rows.setdefault(e.spec.cost_name, {"points": set(), "solved": set(), "T": []})
        r["points"].add(e.point)
        if e.summary.get("success"):
            r["solved"].add(e.point)
            r["T"].append(e.summary["step_time"])
    lines = [f"{'cost':<16}{'points':>8}{'solved':>8}{'gaits':>8}   step time (s)"]
    for name, r in sorted(rows.items()):
        span = f"{min(r['T']):.2f} .. {max(r['T']):.2f}" if r["T"] else "-"
        lines.append(
            f"{name:<16}{len(r['points']):>8}{len(r['solved']):>8}{len(r['T']):>8}   {span}"
        )
    return "\n".join(lines)


def heat_map(library: str | os.PathLike, path: str | os.PathLike, metric: str = "step_time"):
    """A step length × cost map of the lowest-cost branch's ``metric`` (blank: infeasible)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gaitopt.library import Library

    best: dict[tuple[str, float], tuple[float, float]] = {}
    for e in Library(library, create=False).query(success=True):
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

    grid = grid_from_args(args)
    report = sweep(
        grid,
        args.library,
        executor=args.executor,
        workers=args.workers,
        scheduler=args.scheduler,
        refine_to=args.refine,
        progress=not args.json,
    )
    if args.heat_map:
        heat_map(args.library, args.heat_map)
    if args.json:
        print(json.dumps(report.to_dict()))
    else:
        print(summary_table(args.library))
        print(
            f"{report.n_success}/{report.n_total} points solved, {report.n_gaits} gaits, "
            f"{report.wall_seconds:.1f} s -> {report.library}"
        )
    return 0


def register_cli(sub) -> None:
    p = sub.add_parser("sweep", help="solve a grid of gaits into a library (resumable)")
    p.add_argument("--robot", default="compass")
    p.add_argument("--step-length", default="0.1:0.9:0.01", help="START:STOP:STEP or a,b,c")
    p.add_argument("--cost", default=",".join(STUDY_COSTS), help="comma-separated cost names")
    p.add_argument("--friction", default=None, help="values to sweep (range or list)")
    p.add_argument("--torque-limit", default=None, help="values to sweep (range or list)")
    p.add_argument("--step-width", default=None, help="step widths to sweep, m (3D robots)")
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
        metavar="MIN,MAX",
        help="step-time bounds to sweep (repeat for several)",
    )
    p.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUES", help="robot parameter"
    )
    p.add_argument("--scheme", default="lgr")
    p.add_argument("--intervals", type=int, default=None)
    p.add_argument("--degree", type=int, default=4)
    p.add_argument("--impact-validity", action="store_true")
    p.add_argument("--library", default="gaits.sqlite", help="library file (created or resumed)")
    p.add_argument("--executor", default="local", choices=["local", "serial", "dask"])
    p.add_argument("--workers", type=int, default=None)
    p.add_argument(
        "--scheduler", default=None, help="Dask scheduler address (with --executor dask)"
    )
    p.add_argument("--refine", type=float, default=None, metavar="TOL", help="refine meshes to TOL")
    p.add_argument("--heat-map", default=None, help="write a TL x cost map (PNG)")
    p.add_argument("--json", action="store_true", help="end with one JSON object")
    p.set_defaults(func=cmd_sweep)
