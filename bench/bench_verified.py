"""Verified-gait benchmark (prints its figures; not a test).

Every figure here is for gaits verified at the default tolerance (gaitopt.results.verify.Tolerance: max
state error 1e-3, periodicity 1e-4, path constraints within 1 % of their scale between points),
unless a line says otherwise.

- ``--grid``: the study's 324-point grid swept with refinement on (the default): wall time,
  verified points per cost, the state-error distribution of each cost before refinement (the
  default mesh) and after, the mesh sizes reached, how many gaits needed control smoothing, the
  IPOPT iterations their refinements took, and how many branches were dropped as mesh
  artifacts;
- the four costs at TL = 0.5: the lowest verified cost against an independent implementation's
  converged values (N = 320 Hermite–Simpson);
- ``gaitopt solve``'s work at TL = 0.5, effort (default tolerance, problems built): the median of
  several solves from the default guess; and the slow effort branch verified at 1e-4.

Run: python bench/bench_verified.py [--grid [--keep PATH]] [--workers N]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

import numpy as np

from gaitopt.library.store import Library
from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving.solver import GaitSolver
from gaitopt.sweeps.pipeline import Grid, sweep

INDEPENDENT = {"swing-angle": -3.0415, "swing-velocity": 0.32341, "constant": 55.075}
SLOW_EFFORT = 0.86539  # T = 2.6441 s


def _quantiles(values) -> str:
    if not values:
        return "-"
    q = np.quantile(values, [0.5, 0.9, 1.0])
    return f"median {q[0]:.1e}, 90% {q[1]:.1e}, max {q[2]:.1e}"


def grid(workers: int, keep: str | None = None) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = keep or os.path.join(tmp, "study.sqlite")
        if keep and os.path.exists(keep):
            raise SystemExit(f"--keep {keep}: the file exists; name a new one (a sweep resumes)")
        report = sweep(Grid(), path, workers=workers)
        print(
            f"study grid, refined to the default tolerance, {workers} workers: "
            f"{report.wall_seconds:.1f} s wall"
        )
        print(
            f"  {report.n_verified}/{report.n_total} points with a verified gait "
            f"{report.n_verified_by_cost}; {report.n_verified_gaits} verified gaits of "
            f"{report.n_gaits} stored; {report.n_dropped} branches dropped after refinement"
        )
        library_figures(path)


def library_figures(path: str) -> None:
    """Per cost, of a refined library's stored gaits: state errors before and after refinement,
    meshes reached, and the IPOPT work their refinements took (iterations, and seconds per
    iteration). Why the work: wall times on a shared machine drift by 10 % between runs (the same
    solve measured 28.6 and 33 ms per iteration an hour apart); iterations do not."""
    with Library(path) as lib:
        entries = lib.query(success=True)
        for cost in sorted({e.spec.cost_name for e in entries}):
            mine = [e for e in entries if e.spec.cost_name == cost]
            reports = [e.gait().verification for e in mine]
            before = [r["first_mesh_error"] for r in reports]  # the sweep's pass, default mesh
            after = [e.summary["max_state_error"] for e in mine]
            sizes = [e.spec.intervals for e in mine]
            smoothed = sum(bool(e.summary.get("smoothing")) for e in mine)
            degrees = sorted({e.spec.degree for e in mine})
            work = [r.get("refinement") or {} for r in reports]
            iterations = sum(w.get("iterations", 0) for w in work)
            seconds = sum(w.get("solve_seconds", 0.0) for w in work)
            print(f"  {cost}: {len(mine)} gaits")
            print(f"    state error on the default mesh: {_quantiles(before)}")
            print(f"    after refinement:                {_quantiles(after)}")
            print(
                f"    intervals reached: median {statistics.median(sizes):g}, max "
                f"{max(sizes)}; degrees {degrees}; {smoothed} with control smoothing"
            )
            print(
                f"    refinement of the stored gaits: {iterations} IPOPT iterations, "
                f"{seconds:.1f} s ({1e3 * seconds / max(iterations, 1):.1f} ms each)"
            )


def at_half_metre() -> None:
    solver = GaitSolver(GaitProblem("compass", "lgr"))
    print("TL = 0.5, lowest verified cost against the independent converged values")
    for cost, target in INDEPENDENT.items():
        start = time.perf_counter()
        gait = solver.solve(0.5, cost, engine="casadi")
        seconds = time.perf_counter() - start
        gap = (gait.cost - target) / abs(target)
        print(
            f"  {cost:<15} {gait.cost:.5f} vs {target} ({gap:+.2%}), verified {gait.verified}, "
            f"error {gait.verification['max_state_error']:.1e}, {gait.spec.intervals} intervals, "
            f"smoothing {gait.summary()['smoothing'] or 0:g}, {seconds:.2f} s"
        )
    slow = solver.solve(0.5, "effort", step_time_guess=2.6, tolerance=1e-4, engine="casadi")
    print(
        f"  effort, slow branch at 1e-4: {slow.cost:.5f} (T {slow.step_time:.4f} s) vs "
        f"{SLOW_EFFORT} (T 2.6441 s), verified {slow.verified}"
    )


def solve_speed(repeats: int = 7) -> None:
    solver = GaitSolver(GaitProblem("compass", "lgr"))
    solver.solve(0.5, "effort")  # builds the problems refinement uses (kept by the solver)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        gait = solver.solve(0.5, "effort")
        times.append(time.perf_counter() - start)
    print(
        f"solve TL 0.5 effort, default guess, verified ({gait.verified}, error "
        f"{gait.verification['max_state_error']:.1e}, {gait.spec.intervals} intervals): median "
        f"{statistics.median(times):.3f} s over {repeats} (solves, refinement and numeric-"
        f"Pinocchio verification; problems built)"
    )
    for built in ("building the problems of the meshes it reaches", "problems built"):
        start = time.perf_counter()
        slow = solver.solve(0.5, "effort", step_time_guess=2.6, tolerance=1e-4)
        print(
            f"slow effort branch verified at 1e-4, {built}: {time.perf_counter() - start:.2f} s "
            f"(verified {slow.verified}, T {slow.step_time:.3f} s, {slow.spec.intervals}x"
            f"{slow.spec.degree}, {slow.summary()['total_iterations']} iterations)"
        )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--grid", action="store_true")
    parser.add_argument("--keep", metavar="PATH", help="keep the grid's library at PATH")
    args = parser.parse_args()
    solve_speed()
    at_half_metre()
    if args.grid:
        grid(args.workers, args.keep)


if __name__ == "__main__":
    main()
