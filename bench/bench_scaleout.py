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
  one swept before this schedule existed), and between the Dask and the process-pool run.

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
     | --compare LIB REFERENCE
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import replace

import numpy as np

from gaitopt.library.store import Library
from gaitopt.sweeps.grid import Grid
from gaitopt.sweeps.pipeline import sweep
from gaitopt.sweeps.schedule import SCHEDULES
from gaitopt.sweeps.taskgraph import TaskGraph, critical_path, replay, tasks_path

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


def lowest_costs(path) -> dict[tuple, float]:
    """Each point's lowest verified cost, by (cost name, step length, width, turning)."""
    out: dict[tuple, float] = {}
    with Library(path) as lib:
        for e in lib.query(verified=True):
            if (e.summary.get("stride") or {}).get("step") == "B":
                continue
            s = e.spec
            key = (s.cost_name, round(s.step_length, 4), round(s.step_width, 4), s.turning)
            out[key] = min(out.get(key, np.inf), e.cost)
    return out


def compare(path, reference, name: str) -> None:
    """How many points have the same lowest verified cost as ``reference`` (to 0.1 %)."""
    mine, theirs = lowest_costs(path), lowest_costs(reference)
    points = sorted(set(mine) | set(theirs))
    same = lower = higher = missing = 0
    worst = (0.0, None)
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
        if abs(gap) > abs(worst[0]):
            worst = (gap, p)
    print(
        f"  lowest verified cost against {name}: {same}/{len(points)} points within 0.1 %, "
        f"{lower} lower, {higher} higher, {missing} verified in one only; largest gap "
        f"{worst[0]:+.3%} at {worst[1]}"
    )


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
    args = parser.parse_args()
    if args.compare:  # e.g. a library still being swept: the points it holds so far
        compare(*args.compare, args.compare[1])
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
            compare(libraries[last], args.reference, args.reference)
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
