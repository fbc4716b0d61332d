"""3D walking benchmark (prints its figures; not a test).

Bolt (ODRI, quaternion free-flyer, 3D point contacts) at a step length of 0.15 m and a step width
of 0.2 m with the effort cost, at the default LGR resolution: solve time from the default guess
(IPOPT only, and with the guess's IK), warm-started from the neighbouring gait at 0.14 m, IPOPT
iterations and time per iteration, NLP size, and the verified errors (forward simulation with numeric
Pinocchio on the manifold). The compass's figures are printed beside it. Targets (issue 10): Bolt
from the default guess <= 5 s, warm <= 0.5 s, on this 2-core machine.

Run: python bench/bench_3d.py [--robots bolt compass] [--repeats N]
"""

import argparse
import statistics
import time

from gaitopt.problem import GaitProblem
from gaitopt.solver import GaitSolver

CASES = {"bolt": (0.15, 0.2), "compass": (0.5, 0.0)}


def measure(robot: str, repeats: int) -> dict:
    step, width = CASES[robot]
    t0 = time.perf_counter()
    problem = GaitProblem(robot, "lgr")
    solver = GaitSolver(problem)
    first = solver.solve(step, "effort", step_width=width)  # builds the NLP and the solver
    build = time.perf_counter() - t0 - first.solve_seconds
    neighbour = solver.solve(step - 0.01, "effort", step_width=width, verify=False)
    cold, total, warm = [], [], []
    for _ in range(repeats):
        start = time.perf_counter()
        g = solver.solve(step, "effort", step_width=width, verify=False)
        total.append(time.perf_counter() - start)
        cold.append(g.solve_seconds)
        w = solver.solve(step, "effort", step_width=width, guess=neighbour, verify=False)
        warm.append(w.solve_seconds)
    ver = first.verification
    built = problem.built
    return {
        "robot": robot,
        "nq/nv/nu": f"{problem.robot.nq}/{problem.robot.nv}/{problem.robot.nu}",
        "intervals": problem.transcription.intervals,
        "variables": built.x.size,
        "constraints": len(built.lbg),
        "build_s": build,
        "cold_s": statistics.median(cold),
        "cold_with_guess_s": statistics.median(total),
        "cold_iter": g.iterations,
        "ms_per_iter": 1e3 * statistics.median(cold) / max(g.iterations, 1),
        "warm_s": statistics.median(warm),
        "warm_iter": w.iterations,
        "T": first.step_time,
        "cost": first.cost,
        "success": first.success,
        "position_error": ver["max_position_error"],
        "state_error": ver["max_state_error"],
        "periodicity_error": ver["periodicity_error"],
        "max_violation": ver["max_violation"],
        "impact_valid": ver["impact_valid"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rows = [measure(robot, args.repeats) for robot in args.robots]
    for key in rows[0]:
        cells = [f"{r[key]:.3g}" if isinstance(r[key], float) else str(r[key]) for r in rows]
        print(f"{key:>18}  " + "  ".join(f"{c:>12}" for c in cells))


if __name__ == "__main__":
    main()
