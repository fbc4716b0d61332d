"""Solve-time benchmark (prints its figures; not a test).

For the compass at TL = 0.5 with the effort cost, per transcription at its default resolution:
median solve time from the default guess (IPOPT only, and end to end with the guess), median
warm-started solve from the neighbouring gait TL = 0.49, iterations, the verified state error
(q and v) and position error (q, rad), and the same for the five-link walker. Targets (issue 3):
cold <= 0.2 s, warm <= 0.01 s, state error <= 1e-4 rad, on this 2-core machine.

Run: python bench/bench_solve.py [--repeats N]
"""

import argparse
import statistics
import time

from gaitopt.problem.formulation import DEFAULT_INTERVALS, GaitProblem
from gaitopt.solving.solver import GaitSolver


def measure(robot: str, scheme: str, step: float, repeats: int) -> dict:
    t0 = time.perf_counter()
    problem = GaitProblem(robot, scheme)
    solver = GaitSolver(problem)
    first = solver.solve(step, "effort")  # builds the NLP and the solver
    build = time.perf_counter() - t0
    neighbour = solver.solve(step - 0.01, "effort", verify=False)
    cold, total, warm = [], [], []
    for _ in range(repeats):
        start = time.perf_counter()
        g = solver.solve(step, "effort", verify=False)
        total.append(time.perf_counter() - start)
        cold.append(g.solve_seconds)
        w = solver.solve(step, "effort", guess=neighbour, verify=False)
        warm.append(w.solve_seconds)
    return {
        "robot": robot,
        "scheme": scheme,
        "intervals": problem.transcription.intervals,
        "variables": problem.built.x.size,
        "build_s": build,
        "cold_s": statistics.median(cold),
        "cold_with_guess_s": statistics.median(total),
        "cold_iter": g.iterations,
        "warm_s": statistics.median(warm),
        "warm_iter": w.iterations,
        "state_error": first.verification["max_state_error"],
        "position_error": first.verification["max_position_error"],
        "cost": first.cost,
        "T": first.step_time,
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    rows = [measure("compass", s, 0.5, args.repeats) for s in DEFAULT_INTERVALS]
    rows.append(measure("five_link", "lgr", 0.4, max(3, args.repeats // 2)))
    head = (
        f"{'robot':<10}{'scheme':<17}{'N':>4}{'vars':>6}{'build s':>9}{'cold s':>9}"
        f"{'+guess s':>9}{'it':>4}{'warm s':>9}{'it':>4}{'state err':>11}{'q err':>10}"
        f"{'cost':>9}{'T s':>7}"
    )
    print(head)
    for r in rows:
        print(
            f"{r['robot']:<10}{r['scheme']:<17}{r['intervals']:>4}{r['variables']:>6}"
            f"{r['build_s']:>9.3f}{r['cold_s']:>9.4f}{r['cold_with_guess_s']:>9.4f}"
            f"{r['cold_iter']:>4}{r['warm_s']:>9.4f}{r['warm_iter']:>4}{r['state_error']:>11.2e}"
            f"{r['position_error']:>10.2e}"
            f"{r['cost']:>9.3f}{r['T']:>7.3f}"
        )


if __name__ == "__main__":
    main()
