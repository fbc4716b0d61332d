"""``gaitopt sweep``: solve a grid of gaits into a library (resumable), with a summary and heat map."""

from __future__ import annotations

import argparse
import json
import sys

from gaitopt import inputs
from gaitopt.cli.common import (
    EXIT_FAILED,
    add_position_bound_argument,
    add_posture_arguments,
    add_structure_arguments,
    add_verbose_argument,
    add_verification_arguments,
    arg,
    figure_formats,
    posture_overrides,
)
from gaitopt.sweeps.grid import STUDY_COSTS, Grid
from gaitopt.sweeps.pipeline import SweepInterrupted, sweep
from gaitopt.sweeps.report import parallel_summary, summary_table
from gaitopt.sweeps.schedule import SCHEDULES


def _floats(text: str, name: str = "value") -> tuple[float, ...]:
    """``"0.1:0.9:0.01"`` (start:stop:step, inclusive) or ``"0.3,0.5"``."""
    return inputs.number_list(text, name)


def _knob(text: str) -> str | dict[str, float]:
    """A cost name or mix (see :func:`gaitopt.inputs.cost_choice`), or a style label with a
    synthesis recipe (e.g. ``drag``), which sweeps the recipe's cost mix."""
    from gaitopt.styles.synthesis import RECIPES

    name = text.strip()
    return dict(RECIPES[name]) if name in RECIPES else inputs.cost_choice(text)


def grid_from_args(args) -> Grid:
    robot_parameters = {}
    for item in args.param:
        name, values = inputs.assignment(item, "--param")
        robot_parameters[name] = _floats(values, f"--param {name}")
    return Grid(
        robot=args.robot,
        step_length=inputs.positive_list(args.step_length, "--step-length"),
        cost=tuple(_knob(c) for c in args.cost.split(",")),
        friction=(
            inputs.positive_list(args.friction, "--friction", "friction")
            if args.friction
            else (None,)
        ),
        torque_limit=(
            inputs.positive_list(args.torque_limit, "--torque-limit", "torque")
            if args.torque_limit
            else (None,)
        ),
        step_time=tuple(args.step_time) if args.step_time else (None,),
        velocity_limit=(
            inputs.positive_list(args.velocity_limit, "--velocity-limit", "velocity")
            if args.velocity_limit
            else (None,)
        ),
        position_bounds=(inputs.position_overrides(args.position_bound) or None,),
        robot_parameters=robot_parameters,
        step_width=_floats(args.step_width) if args.step_width else (0.0,),
        turning=_floats(args.turning, "--turning") if args.turning else (0.0,),
        posture=(posture_overrides(args) or None,),
        scheme=args.scheme,
        intervals=args.intervals,
        degree=args.degree,
        impact_validity=args.impact_validity,
    )


def cmd_sweep(args: argparse.Namespace) -> int:
    if args.heat_map:
        inputs.output_file(args.heat_map, "--heat-map", allowed=figure_formats())
    grid = grid_from_args(args)
    if args.cut_for is not None and args.schedule != "segments":
        raise inputs.InputError(
            f"--cut-for {args.cut_for} cuts lines into segments: add --schedule segments "
            "(the serial schedule cuts no line)"
        )
    # Ctrl-C and SIGTERM (gaitopt.cli.commands turns both into Interrupted) end a sweep with its
    # workers stopped and a summary of what was kept.
    try:
        report = sweep(
            grid,
            args.library,
            executor=args.executor,
            workers=args.workers,
            scheduler=args.scheduler,
            tolerance=args.tolerance,
            refine=not args.no_refine,
            progress=not args.json,
            budget=args.budget,
            verbose=args.verbose,
            schedule=args.schedule,
            parallelism=args.cut_for,
        )
    except SweepInterrupted as stop:
        r = stop.report
        print(
            f"\ngaitopt sweep: interrupted; kept {r.n_gaits} gaits ({r.n_verified}/{r.n_total} "
            f"points solved and verified) in {r.library}; run the same command again to resume",
            file=sys.stderr,
        )
        return stop.exit_status
    if args.heat_map:
        from viz.heatmap import heat_map

        heat_map(args.library, args.heat_map)
    for note in report.notes:
        print(f"gaitopt sweep: {note}", file=sys.stderr)
    if args.json:
        print(json.dumps(report.to_dict()))
    else:
        print(summary_table(args.library))
        print(
            f"{report.n_verified}/{report.n_total} points solved and verified "
            f"({report.n_success} converged), {report.n_verified_gaits} verified gaits of "
            f"{report.n_gaits} stored, {report.n_dropped} dropped as mesh artifacts, "
            f"{report.wall_seconds:.1f} s -> {report.library}"
        )
        print(parallel_summary(report))
    if report.n_unstored:
        print(
            f"gaitopt sweep: error: {report.n_unstored} solved gaits could not be stored "
            f"({report.store_error}); the other gaits are kept",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return 0


def register(sub) -> None:
    p = sub.add_parser("sweep", help="solve a grid of gaits into a library (resumable)")
    p.add_argument("--robot", default="compass")
    p.add_argument("--step-length", default="0.1:0.9:0.01", help="START:STOP:STEP or a,b,c")
    p.add_argument(
        "--cost",
        default=",".join(STUDY_COSTS),
        help="comma-separated cost names, mixes or style labels (their recipes), e.g. "
        "effort,effort+laban-sustained*2,drag",
    )
    p.add_argument("--friction", default=None, help="values to sweep (range or list)")
    p.add_argument("--torque-limit", default=None, help="values to sweep (range or list)")
    p.add_argument("--step-width", default=None, help="step widths to sweep, m (3D robots)")
    p.add_argument(
        "--turning", default=None, help="heading changes per step to sweep, rad (free-flyers)"
    )
    p.add_argument("--velocity-limit", default=None, help="joint velocity limits to sweep")
    add_position_bound_argument(p)
    add_posture_arguments(p)
    p.add_argument(
        "--step-time",
        action="append",
        default=[],
        type=arg(inputs.step_time, "--step-time"),
        metavar="MIN,MAX",
        help="step-time bounds to sweep (repeat for several)",
    )
    p.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUES", help="robot parameter"
    )
    add_structure_arguments(p)
    p.add_argument("--library", default="gaits.sqlite", help="library file (created or resumed)")
    p.add_argument("--executor", default="local", choices=["local", "serial", "dask"])
    p.add_argument("--workers", type=arg(inputs.integer, "--workers", inputs.WORKERS), default=None)
    p.add_argument(
        "--schedule",
        default=SCHEDULES[0],
        type=arg(inputs.choice, "--schedule", SCHEDULES),
        help="serial (default): each line refined as one chain, the same library on any number "
        "of workers; segments: lines cut into segments refined side by side (shorter critical "
        "path; docs/scaleout.md)",
    )
    p.add_argument(
        "--cut-for",
        type=arg(inputs.integer, "--cut-for", inputs.WORKERS),
        default=None,
        metavar="N",
        help="with --schedule segments: cut lines for N workers (default: the workers it runs "
        "on); the same N gives the same library on any machine",
    )
    p.add_argument(
        "--scheduler", default=None, help="Dask scheduler address (with --executor dask)"
    )
    add_verification_arguments(p)
    p.add_argument("--heat-map", default=None, help="write a TL x cost map (PNG)")
    p.add_argument("--json", action="store_true", help="end with one JSON object")
    add_verbose_argument(p, "a line per finished point")
    p.set_defaults(func=cmd_sweep)
