"""Scale-out benchmark (prints its figures; not a test): what more workers buy a verified sweep.

A sweep records every task's duration and dependencies beside its library
(``<library>.tasks.jsonl``, :mod:`gaitopt.sweeps.taskgraph`). This benchmark runs a case's grid
with its lines cut for ``--plan`` workers, on each of ``--measure`` local worker counts (and,
with ``--dask``, on a Dask LocalCluster of the last count), and prints:

- ``work_seconds`` (the sum of the task durations), ``critical_path_seconds`` (the longest
  chain of tasks that waited for one another) and their ratio;
- the wall time the recorded graph predicts for W = 1, 2, 8, 32, 128 workers (list scheduling,
  :func:`gaitopt.sweeps.taskgraph.replay`), beside the measured runs' wall times; also with each
  task's CPU seconds as its duration, which a loaded machine does not stretch;
- every point's lowest verified cost against ``--reference`` (a library of the same grid, e.g.
  one swept with the serial schedule), and between the Dask and the process-pool run; where
  they differ by more than 0.1 %, whether the two gaits are one optimum (their costs within
  0.1 % once both are re-solved on one fine uniform mesh) or two (``--no-converge`` skips it).

Cases: ``study`` (the study's 324-point compass grid, default tolerance), ``core`` (a
core_biped line, TL 0.20-0.35 m at W 0.2 m, effort), ``strides`` (Bolt turning 0.15 rad per
step at TL 0.14-0.17 m, W 0.2 m). ``--replay FILE`` only replays a task graph written before.

Timed runs share the machine: run it under ``flock /tmp/gaitopt-bench.lock`` and read the load
printed with each figure; iteration counts and CPU seconds drift far less than wall times.

``--schedule serial`` runs the default schedule (one chain per line) instead of ``segments``;
``--compare LIB REFERENCE`` only compares two libraries (a library still being swept: the points
it holds so far).

Run: python bench/bench_scaleout.py [--case study] [--plan 32] [--measure 1,2] [--dask]
     [--schedule segments|serial] [--reference LIB] [--keep DIR] | --replay FILE
     | --compare LIB REFERENCE [--case study] [--no-converge]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import replace

import numpy as np

from gaitopt.library.store import Library
from gaitopt.solving.mesh import LADDER, verified_smoothing
from gaitopt.sweeps.grid import Grid
from gaitopt.sweeps.pipeline import sweep
from gaitopt.sweeps.schedule import SCHEDULES
from gaitopt.sweeps.taskgraph import TaskGraph, critical_path, replay, tasks_path
from gaitopt.sweeps.tasks import solver_for, spec_of

CASES = {
    "study": Grid(),
    "core": Grid(
        robot="core_biped",
        step_length=tuple(np.round(np.arange(0.20, 0.3501, 0.01), 2)),
        step_width=(0.2,),
        cost=("effort",),
    ),
    "strides": Grid(
        robot="bolt",
        step_length=(0.14, 0.15, 0.16, 0.17),
        step_width=(0.2,),
        turning=(0.15,),
        cost=("effort",),
    ),
}
#: The independent implementation's converged values at TL 0.5 (N = 320 Hermite-Simpson), as in
#: bench/bench_verified.py.
INDEPENDENT = {"swing-angle": -3.0415, "swing-velocity": 0.32341, "constant": 55.075}
PREDICT_FOR = (1, 2, 8, 32, 128)


def load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def point_key(spec) -> tuple:
    """A point of a grid: (cost name, step length, width, turning)."""
    return (spec.cost_name, round(spec.step_length, 4), round(spec.step_width, 4), spec.turning)


def _lowest_entries(lib: Library) -> dict[tuple, object]:
    """Each point's lowest verified library entry (stride B steps left out)."""
    best: dict[tuple, object] = {}
    for e in lib.query(verified=True):
        if (e.summary.get("stride") or {}).get("step") == "B":
            continue
        key = point_key(e.spec)
        if key not in best or e.cost < best[key].cost:
            best[key] = e
    return best


def lowest_costs(path) -> dict[tuple, float]:
    """Each point's lowest verified cost, by :func:`point_key`."""
    with Library(path) as lib:
        return {k: e.cost for k, e in _lowest_entries(lib).items()}


def lowest_gaits(path, keys) -> dict[tuple, object]:
    """The lowest verified gait of each point in ``keys``."""
    with Library(path) as lib:
        return {k: e.gait() for k, e in _lowest_entries(lib).items() if k in keys}


#: A fine re-solve that moves a gait's cost by more than this fraction left its optimum's basin.
LEFT = 0.1


def refined_cost(solver, gait, intervals: int) -> float | None:
    """``gait``'s cost re-solved on ``intervals`` uniform intervals, through twice its own mesh
    first (each solve warm from the one before, with its multipliers); None if a solve fails or
    leaves the gait's basin (its cost moved by more than :data:`LEFT`).

    Why in two steps: straight from a stored gait (no multipliers) onto a mesh eight times finer,
    IPOPT sometimes converges to another branch (effort TL 0.73: the fast step, 3x the cost)."""
    guess, built = gait, None
    for n in sorted({min(2 * gait.spec.intervals, intervals), intervals}):
        family = solver.on_mesh(n, gait.spec.degree)
        spec = replace(gait.spec, intervals=n)
        guess = family.solve_spec(
            spec,
            guess=guess,
            guess_problem=built,
            smoothing=verified_smoothing(gait),
            verify=False,
        )
        built = family.built
        if not guess.success:
            return None
    moved = abs(guess.cost - gait.cost) / max(abs(gait.cost), 1e-12)
    return guess.cost if moved <= LEFT else None


def fine_intervals(a, b) -> int:
    """Four times the larger of two gaits' meshes, on the ladder (at most its top).

    Why four: at twice, some pairs still differ by the mesh (swing-angle TL 0.36: -3.5903
    against -3.5700 on 160 intervals, both -3.5699 on 256)."""
    want = 4 * max(a.spec.intervals, b.spec.intervals)
    return next((n for n in LADDER if n >= want), LADDER[-1])


def same_optima(grid: Grid, path, reference, keys) -> None:
    """Whether the points whose lowest verified costs differ hold one optimum or two.

    Why: a verified gait's cost is resolved only as far as the tolerance asks (the TL 0.5 costs
    differ from the converged values by 0.1-0.4 %, and small costs by more), so two schedules
    that reach one optimum on different meshes differ by more than 0.1 %. Each pair is re-solved
    on one fine uniform mesh (:func:`fine_intervals`, :func:`refined_cost`): within 0.1 % there,
    it is one optimum resolved differently; otherwise two."""
    if not keys:
        return
    mine, theirs = lowest_gaits(path, keys), lowest_gaits(reference, keys)
    solvers = {}
    for line in grid.lines():
        spec = spec_of(line, line.step_lengths[0])
        solvers[(spec.cost_name, round(spec.step_width, 4), spec.turning)] = solver_for(line)
    one, lower, higher, failed = 0, [], [], []
    for key in sorted(keys):
        a, b = mine.get(key), theirs.get(key)
        solver = solvers.get((key[0], key[2], key[3]))
        if a is None or b is None or solver is None:
            failed.append(key)
            continue
        n = fine_intervals(a, b)
        fine = [refined_cost(solver, g, n) for g in (a, b)]
        if None in fine:
            failed.append(key)
            continue
        gap = (fine[0] - fine[1]) / max(abs(fine[1]), 1e-12)
        if abs(gap) <= 1e-3:
            one += 1
        else:
            (lower if gap < 0 else higher).append((key, gap))
    print(
        f"  of the {len(keys)} points that differ by more than 0.1 %, re-solved on a fine mesh: "
        f"{one} one optimum, {len(lower)} a lower optimum here, {len(higher)} a higher one, "
        f"{len(failed)} not compared"
    )
    for key, gap in lower + higher:
        print(f"    {key}: {gap:+.3%} on the fine mesh")
    for key in failed:
        print(f"    {key}: not compared (a fine solve failed or left the gait's optimum)")


def compare(path, reference, name: str) -> list[tuple]:
    """How many points have the same lowest verified cost as ``reference`` (to 0.1 %); the
    points that differ."""
    mine, theirs = lowest_costs(path), lowest_costs(reference)
    points = sorted(set(mine) | set(theirs))
    same = lower = higher = missing = 0
    worst = (0.0, None)
    differ = []
    for p in points:
        if p not in mine or p not in theirs:
            missing += 1
            continue
        gap = (mine[p] - theirs[p]) / max(abs(theirs[p]), 1e-12)
        if abs(gap) <= 1e-3:
            same += 1
        elif gap < 0:
            lower += 1
        else:
            higher += 1
        if abs(gap) > 1e-3:
            differ.append(p)
        if abs(gap) > abs(worst[0]):
            worst = (gap, p)
    print(
        f"  lowest verified cost against {name}: {same}/{len(points)} points within 0.1 %, "
        f"{lower} lower, {higher} higher, {missing} verified in one only; largest gap "
        f"{worst[0]:+.3%} at {worst[1]}"
    )
    return differ


def half_metre(path) -> None:
    costs = lowest_costs(path)
    for cost, target in INDEPENDENT.items():
        got = [c for (n, tl, _, _), c in costs.items() if n == cost and abs(tl - 0.5) < 1e-9]
        if got:
            print(
                f"  TL 0.5 {cost}: {got[0]:.5f} vs converged {target} ({got[0] / target - 1:+.2%})"
            )


def print_graph(graph: TaskGraph, measured: dict[int, float]) -> None:
    tasks = graph.tasks
    work, (cp, chain) = graph.work_seconds, critical_path(tasks)
    cpu = [replace(t, seconds=t.cpu_seconds) for t in tasks]
    cpu_work, cpu_cp = sum(t.seconds for t in cpu), critical_path(cpu)[0]
    builds = sum(t.build_seconds for t in tasks)
    kinds = {}
    for t in tasks:
        kinds[t.kind] = kinds.get(t.kind, 0.0) + t.seconds
    print(
        f"  {len(tasks)} tasks on {graph.meta.get('workers')} workers: work_seconds {work:.1f}, "
        f"critical_path_seconds {cp:.1f} ({cp / max(work, 1e-9):.1%} of the work), wall "
        f"{graph.meta.get('wall_seconds', 0):.1f} s; of the work {builds:.1f} s building problems"
    )
    print("  work by kind: " + ", ".join(f"{k} {v:.1f} s" for k, v in sorted(kinds.items())))
    print("  critical path: " + " -> ".join(f"{tasks[i].label} ({tasks[i].seconds:.1f} s)"
                                            for i in chain))  # fmt: skip
    print(
        f"  in CPU seconds: work {cpu_work:.1f}, critical path {cpu_cp:.1f} "
        f"({cpu_cp / max(cpu_work, 1e-9):.1%})"
    )
    print("  W      predicted wall   (from CPU seconds)   measured")
    for w in PREDICT_FOR:
        seen = f"{measured[w]:.1f} s" if w in measured else "-"
        print(f"  {w:<6} {replay(tasks, w):>10.1f} s {replay(cpu, w):>14.1f} s {seen:>14}")


def run(
    grid: Grid,
    path: str,
    workers: int,
    plan: int,
    executor: str = "local",
    schedule: str = "segments",
) -> float:
    cutting = f"lines cut for {plan}" if schedule == "segments" else "serial schedule"
    print(f"{executor} run, {workers} workers, {cutting} ({load()})", flush=True)
    start = time.perf_counter()
    report = sweep(
        grid, path, executor=executor, workers=workers, parallelism=plan, schedule=schedule
    )
    wall = time.perf_counter() - start
    print(
        f"  {report.n_verified}/{report.n_total} points verified, {report.n_gaits} gaits; "
        f"{wall:.1f} s wall ({load()})"
    )
    for note in report.notes:
        print(f"  note: {note}")
    return wall


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--case", choices=sorted(CASES), default="study")
    parser.add_argument("--plan", type=int, default=32, help="workers the lines are cut for")
    parser.add_argument("--measure", default="2", help="local worker counts to run, e.g. 1,2")
    parser.add_argument("--dask", action="store_true", help="also on a Dask LocalCluster")
    parser.add_argument("--reference", help="a library of the same grid to compare costs with")
    parser.add_argument("--keep", help="keep the libraries in this directory")
    parser.add_argument("--replay", metavar="FILE", help="only replay this task graph")
    parser.add_argument(
        "--schedule", choices=SCHEDULES, default="segments", help="the sweep's schedule"
    )
    parser.add_argument(
        "--compare", nargs=2, metavar=("LIB", "REFERENCE"), help="only compare two libraries"
    )
    parser.add_argument(
        "--no-converge",
        action="store_true",
        help="do not re-solve the points whose costs differ on a fine mesh",
    )
    args = parser.parse_args()
    if args.compare:  # e.g. a library still being swept: the points it holds so far
        differ = compare(*args.compare, args.compare[1])
        if not args.no_converge:
            same_optima(CASES[args.case], *args.compare, differ)
        return
    if args.replay:
        print(f"task graph {args.replay}")
        print_graph(TaskGraph.read(args.replay), {})
        return
    grid = CASES[args.case]
    counts = [int(w) for w in args.measure.split(",") if w]
    with tempfile.TemporaryDirectory() as tmp:
        where = args.keep or tmp
        os.makedirs(where, exist_ok=True)
        measured, libraries = {}, {}
        for w in counts:
            path = os.path.join(where, f"{args.case}-plan{args.plan}-w{w}.sqlite")
            if os.path.exists(path):
                raise SystemExit(f"{path} exists: a sweep would resume it; name a new --keep")
            measured[w] = run(grid, path, w, args.plan, schedule=args.schedule)
            libraries[w] = path
        last = counts[-1]
        print(f"{args.case}: the task graph of the {last}-worker run, replayed")
        print_graph(TaskGraph.read(tasks_path(libraries[last])), measured)
        if args.reference:
            differ = compare(libraries[last], args.reference, args.reference)
            if not args.no_converge:
                same_optima(grid, libraries[last], args.reference, differ)
        if args.case == "study":
            half_metre(libraries[last])
        for w in counts[:-1]:
            compare(libraries[w], libraries[last], f"the {last}-worker run ({w} workers)")
        if args.dask:
            path = os.path.join(where, f"{args.case}-plan{args.plan}-dask{last}.sqlite")
            run(grid, path, last, args.plan, executor="dask", schedule=args.schedule)
            compare(path, libraries[last], f"the {last}-worker process-pool run (Dask)")
            print_graph(TaskGraph.read(tasks_path(path)), {})


if __name__ == "__main__":
    main()
