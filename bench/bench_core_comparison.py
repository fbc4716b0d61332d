"""The study's design comparison (prints its figures; not a test): the core-actuated prototype
against the same body with a passive core, over step length × the study's four costs.

Both designs are swept into one library (resumable: a second run only prints), then
:func:`gaitopt.compare.design_comparison` reports, per cost and design, the step lengths walked with a
verified gait and the spread (min..max) of their style descriptors, lateral sway included.

Run: python bench/bench_core_comparison.py [--library core.sqlite] [--step-length 0.2,0.3,0.4]
"""

import argparse
import time

from gaitopt.compare import comparison_table, design_comparison
from gaitopt.sweeps.grid import STUDY_COSTS, Grid
from gaitopt.sweeps.pipeline import sweep

DESIGNS = ("core_biped", "core_biped_passive")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--library", default="core_comparison.sqlite")
    parser.add_argument("--step-length", default="0.2,0.3,0.4")
    parser.add_argument("--cost", default=",".join(STUDY_COSTS))
    parser.add_argument("--step-width", type=float, default=0.2)
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    steps = tuple(float(s) for s in args.step_length.split(","))
    for robot in DESIGNS:
        grid = Grid(
            robot=robot,
            step_length=steps,
            cost=tuple(args.cost.split(",")),
            step_width=(args.step_width,),
        )
        start = time.perf_counter()
        report = sweep(grid, args.library, workers=args.workers, progress=False)
        print(
            f"{robot}: {report.n_verified}/{report.n_total} points verified "
            f"({report.n_success} solved), {report.n_gaits} gaits, "
            f"{time.perf_counter() - start:.0f} s"
        )
    print(comparison_table(design_comparison(args.library, list(DESIGNS))))


if __name__ == "__main__":
    main()
