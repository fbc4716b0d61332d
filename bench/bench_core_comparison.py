"""The study's process on its 3D prototype (prints its figures; not a test): the core-actuated
design against the same body with a passive core, each swept over step length × every knob (the
study's four costs and the six style recipes) at a hip-width step, then compared by the range of
walking styles each admits.

Both designs are swept into one library (resumable: a second run only prints), every point
refined until verified at the default tolerance and every point reported. Then
:func:`gaitopt.compare.design_comparison` gives, per knob and design, the step lengths walked and
the spread of the descriptors, and :func:`gaitopt.compare.design_styles` gives, per design, the
knobs that walk and the volume and variance of its verified gaits in the shared style space
(``--figure``: :func:`viz.designs.design_figure`). Run it under ``flock /tmp/gaitopt-bench.lock``
when its times are reported.

Run: python bench/bench_core_comparison.py [--library core.sqlite] [--step-length 0.1:0.4:0.02]
     [--knobs study,recipes] [--workers 2] [--figure designs.png]
"""

import argparse
import time

from gaitopt import inputs
from gaitopt.compare import comparison_table, design_comparison, design_styles, styles_table
from gaitopt.styles.synthesis import RECIPES
from gaitopt.sweeps.grid import STUDY_COSTS, Grid
from gaitopt.sweeps.pipeline import sweep

DESIGNS = ("core_biped", "core_biped_passive")


def knobs(which: str) -> tuple:
    """The costs swept: ``study`` (the four costs), ``recipes`` (the style labels' mixes)."""
    out: list = []
    for name in which.split(","):
        out += list(STUDY_COSTS) if name == "study" else [dict(m) for m in RECIPES.values()]
    return tuple(out)


def unwalked(library: str, designs) -> None:
    """Every point without a verified gait, with why its best gait missed (every point reported)."""
    from gaitopt.compare import knob_name
    from gaitopt.library.store import Library

    with Library(library, create=False) as lib:
        points: dict = {}
        for e in lib.query():
            if e.spec.robot in designs:
                points.setdefault(e.point, []).append(e)
    for entries in points.values():
        if any(e.verified for e in entries):
            continue
        e = min(entries, key=lambda e: e.summary.get("max_state_error") or float("inf"))
        reasons = "; ".join(e.summary.get("verified_reasons") or [e.summary.get("status", "")])
        print(
            f"  not walked: {e.spec.robot} {knob_name(e.spec.cost)} TL {e.spec.step_length:.2f}: {reasons}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--library", default="core_comparison.sqlite")
    parser.add_argument("--step-length", default="0.1:0.4:0.02")
    parser.add_argument("--knobs", default="study,recipes", help="study, recipes or both")
    parser.add_argument("--step-width", type=float, default=0.2)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--designs", nargs="+", default=list(DESIGNS))
    parser.add_argument("--figure", help="write the designs' figure (PNG)")
    args = parser.parse_args()
    steps = inputs.positive_list(args.step_length, "--step-length")
    for robot in args.designs:
        grid = Grid(
            robot=robot, step_length=steps, cost=knobs(args.knobs), step_width=(args.step_width,)
        )
        start = time.perf_counter()
        report = sweep(grid, args.library, workers=args.workers, progress=False)
        print(
            f"{robot}: {report.n_verified}/{report.n_total} points verified "
            f"({report.n_success} solved), {report.n_gaits} gaits stored, "
            f"{time.perf_counter() - start:.0f} s on {args.workers} workers",
            flush=True,
        )
    print(comparison_table(design_comparison(args.library, list(args.designs))))
    unwalked(args.library, args.designs)
    styles = design_styles(args.library, list(args.designs))
    print(styles_table(styles))
    if args.figure:
        from viz.designs import design_figure

        print(f"figure: {design_figure(styles, args.figure)}")


if __name__ == "__main__":
    main()
