"""What watching IPOPT's iterations costs a solve (prints its figures; not a test).

The compass at TL = 0.5 with the effort cost, cold from the default guess, on LGR meshes of 10
and 80 intervals of degree 4: the median IPOPT time (``gait.solve_seconds``) of solves no one
listens to (no iteration callback: every sweep's and command line's) and of solves with a
listener that asks for IPOPT's iterations (the studio's: CasADi's iteration callback reports
each one). Alternated, so that a busy machine's drift hits both alike.

Run: python bench/bench_progress.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics

from gaitopt.model.robot import load_robot
from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving.progress import IpoptIteration, listening
from gaitopt.solving.solver import GaitSolver


def _time(solver: GaitSolver, spec, listen: bool) -> tuple[float, int, int]:
    """IPOPT seconds and iterations of one cold solve, and the iterations a listener heard."""
    heard: list = []
    with listening(heard.append if listen else None, iterations=True):
        gait = solver.solve_spec(spec, coarse=True, verify=False)
    return gait.solve_seconds, gait.iterations, sum(isinstance(e, IpoptIteration) for e in heard)


def measure(intervals: int, repeats: int) -> dict[bool, tuple[float, int, int]]:
    solver = GaitSolver(GaitProblem(load_robot("compass"), "lgr", intervals, 4))
    spec = solver.spec(0.5, "effort")
    for listen in (False, True):
        _time(solver, spec, listen)  # build both IPOPT solvers first
    times: dict[bool, list[float]] = {False: [], True: []}
    last = {}
    for _ in range(repeats):
        for listen in (False, True):
            seconds, iterations, heard = _time(solver, spec, listen)
            times[listen].append(seconds)
            last[listen] = (iterations, heard)
    return {k: (statistics.median(v), *last[k]) for k, v in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    print(f"{'mesh':<8}{'unwatched':>16}{'iterations heard':>20}{'per iteration':>16}  iterations")
    for intervals in (10, 80):
        row = measure(intervals, args.repeats)
        (plain, n, _), (watched, _, heard) = row[False], row[True]
        extra = (watched - plain) / max(n, 1)
        print(
            f"{f'{intervals}x4':<8}{plain * 1e3:13.1f} ms{watched * 1e3:17.1f} ms"
            f"{extra * 1e3:13.3f} ms  {n} (heard {heard})"
        )


if __name__ == "__main__":
    main()
