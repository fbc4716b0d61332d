"""Sweep benchmark (prints its figures; not a test).

- one continuation pass over the study's 324-point grid (81 step lengths x 4 costs), one
  step-time guess, ascending, in the sweep's segments of ~20 step lengths, no verification
  (issue 4 target: <= 5 s wall);
- the whole sweep on the coarse path (``refine=False``, i.e. ``--no-refine``): multi-start (2
  step-time guesses x both directions), retries, every kept gait verified (and marked, most as not
  verified: the default mesh misses the tolerance), written to a library, with counts per cost.
  Refined, verified sweeps: bench/bench_verified.py --grid;
- with --scaling: wall time against grid size (81, 324, 1296 points) and number of workers.

Run: python bench/bench_sweep.py [--scaling] [--workers N]
"""

import argparse
import os
import tempfile
import time
from dataclasses import replace

import numpy as np

from gaitopt.sweeps.executors import make_executor
from gaitopt.sweeps.grid import Grid, segments
from gaitopt.sweeps.pipeline import sweep
from gaitopt.sweeps.tasks import run_pass


def one_pass(grid: Grid, workers: int) -> float:
    pool = make_executor("local", workers)
    try:
        # the sweep's own unit of work: segments of ~20 step lengths, each a continuation path
        # (the plain problem of the coarse path, as sweep(..., refine=False) solves it)
        lines = [replace(p, plain=True) for line in grid.lines() for p in segments(line, 20)]
        # warm every worker's problem cache so the figure is the pass, not the build
        warmup = [pool.submit(run_pass, lines[i % len(lines)], 0.64, False) for i in range(workers)]
        list(pool.as_completed(warmup))
        start = time.perf_counter()
        futures = [pool.submit(run_pass, line, 0.64, False) for line in lines]
        results = [f.result() for f in pool.as_completed(futures)]
        seconds = time.perf_counter() - start
    finally:
        pool.close()
    solved = sum(g.success for run in results for g in run)
    print(f"  one pass: {len(grid)} points, {solved} solved, {seconds:.2f} s wall")
    return seconds


def full(grid: Grid, workers: int) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        report = sweep(grid, os.path.join(tmp, "lib.sqlite"), workers=workers, refine=False)
    print(
        f"  full coarse sweep (--no-refine): {report.n_total} points, {report.n_success} "
        f"converged {report.n_success_by_cost}, {report.n_verified} verified, {report.n_gaits} "
        f"gaits, {report.wall_seconds:.2f} s wall"
    )
    return report.wall_seconds


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--scaling", action="store_true")
    args = parser.parse_args()
    study = Grid()
    print(f"study grid, {args.workers} workers")
    one_pass(study, args.workers)
    full(study, args.workers)
    if args.scaling:
        for n in (21, 81, 324):
            grid = Grid(step_length=tuple(np.round(np.linspace(0.1, 0.9, n), 4)))
            print(f"grid of {len(grid)} points")
            for w in sorted({1, args.workers}):
                print(f" workers {w}")
                one_pass(grid, w)


if __name__ == "__main__":
    main()
