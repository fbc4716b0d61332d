"""The ``gaitopt`` command line: solve one gait, sweep a library, show a gait, run the studio.

Bad input (unknown robot, cost or scheme, a step the legs cannot reach, a missing file) is reported
in one line naming the problem and the valid choices, with exit status 2, before anything is
solved and before any output is attempted (output directories must exist). A solve that fails is
still a result: it is printed (and saved with ``--out``) and the exit status is 1. Ctrl-C ends a
command with status 130 (a sweep first says what it kept). Every option has one syntax in every
command (e.g. ``--step-time MIN,MAX``); the checks live in :mod:`gaitopt.inputs`.
"""

from __future__ import annotations

import argparse
import json
import sqlite3
import sys
from pathlib import Path

from gaitopt import inputs
from gaitopt.gait import Gait, jsonable
from gaitopt.inputs import arg
from gaitopt.robot import load_robot
from gaitopt.transcription import SCHEMES

EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 1, 2, 130


def _parameters(items: list[str]) -> dict[str, float]:
    """``["leg_length=1.2", ...]`` as a dict, with a clear error for a malformed item."""
    out = {}
    for item in items:
        name, value = inputs.assignment(item, "--param")
        out[name] = inputs.number(value, f"--param {name}")
    return out


def _add_problem_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", default="compass", help="shipped robot name or path to a robot.toml")
    p.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="robot parameter"
    )
    p.add_argument("--scheme", default="lgr", choices=list(SCHEMES))
    p.add_argument(
        "--intervals",
        type=arg(inputs.integer, "--intervals", inputs.INTERVALS),
        default=None,
        help="collocation intervals",
    )
    p.add_argument(
        "--degree",
        type=arg(inputs.integer, "--degree", inputs.DEGREES),
        default=4,
        help="LGR polynomial degree (1-9)",
    )
    p.add_argument(
        "--impact-validity",
        action="store_true",
        help="require a valid impact (normal impulse >= 0, trailing foot lifts off)",
    )


def add_verification_arguments(p: argparse.ArgumentParser) -> None:
    """--tolerance and --no-refine, the same for every command that solves."""
    p.add_argument(
        "--tolerance",
        type=arg(inputs.tolerance, "--tolerance"),
        default=1e-3,
        metavar="TOL",
        help="verified max state error (q and v) a gait must meet; meshes are refined until it "
        "does (periodicity TOL/10, path constraints within 1%% of their scale). Default 1e-3",
    )
    p.add_argument(
        "--no-refine",
        action="store_true",
        help="solve on the given mesh only (fast); the gait is still verified, and is stored "
        "as not verified unless that mesh happens to meet the tolerance",
    )


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def print_summary(gait: Gait) -> None:
    s = gait.summary()
    print(f"{s['robot']} step {s['step_length']:.3f} m, cost {s['cost_name']} ({s['scheme']})")
    iterations = f"{s['iterations']} iterations"
    if s.get("total_iterations") not in (None, s["iterations"]):
        iterations += f" on the final mesh, {s['total_iterations']} in all"
    print(f"  success           {s['success']}  ({s['status']}, {iterations})")
    for key in ("cost", "step_time", "speed", "solve_seconds"):
        print(f"  {key:<17} {_fmt(s[key])}")
    print(f"  verified          {_verdict(gait)}")
    print(f"  mesh              {s['intervals']} intervals of degree {s['degree']}{_smoothed(s)}")
    for key in (
        "max_state_error",
        "max_position_error",
        "periodicity_error",
        "max_violation",
        "impact_valid",
    ):
        print(f"    {key:<18} {_fmt(s[key])}")
    for reason in s.get("verified_reasons") or []:
        print(f"    not met: {reason}")


def _verdict(gait: Gait) -> str:
    if gait.verified is None:
        return "not verified at a tolerance"
    tolerance = f"at state tolerance {gait.tolerance:g}"
    if gait.verified:
        return f"yes, {tolerance}"
    stopped = (gait.verification.get("refinement") or {}).get("stopped")
    return f"NO, {tolerance}" + (f" (refinement stopped: {stopped})" if stopped else "")


def _smoothed(summary: dict) -> str:
    weight = summary.get("smoothing")
    return f", control smoothing {weight:g}" if weight else ""


def cmd_solve(args: argparse.Namespace) -> int:
    from gaitopt.problem import GaitProblem
    from gaitopt.solver import GaitSolver, as_tolerance
    from gaitopt.styles import cli as styles_cli

    tolerance = as_tolerance(args.tolerance)
    # Every output is checked before the solve: no work is done that cannot be kept.
    out = inputs.output_file(args.out, "--out", ".npz") if args.out else None
    if args.html:
        inputs.output_file(args.html, "--html")
    if args.png:
        inputs.output_file(args.png, "--png", allowed=(".png", ".svg"))
    robot = load_robot(args.robot, **_parameters(args.param))
    problem = GaitProblem(
        robot, args.scheme, args.intervals, args.degree, impact_validity=args.impact_validity
    )
    args.cost = styles_cli.solve_cost(problem, args)  # --style / --effort: style cost terms
    solver = GaitSolver(problem)
    bounds = {}
    if args.step_time:
        bounds["step_time"] = args.step_time
    # Validate the whole request before any work is done.
    from gaitopt.sweep import position_overrides

    spec = solver.spec(
        args.step_length,
        args.cost,
        friction=args.friction,
        torque_limit=args.torque_limit,
        velocity_limit=args.velocity_limit,
        position_bounds=position_overrides(args.position_bound),
        step_width=args.step_width,
        **bounds,
    )
    if args.turning:  # a turning gait is a two-step stride: see gaitopt.stride
        from gaitopt.stride import solve_command

        return solve_command(solver, spec, args, tolerance, out)
    gait = solver.solve_spec(
        spec, step_time_guess=args.step_time_guess, tolerance=tolerance, coarse=True
    )
    if gait.success and not args.no_refine:
        gait = solver.refine(gait, tolerance)  # finer meshes keep the problem's style terms
    if out:
        out = gait.save(out)
    _views(gait, robot, args)
    summary = styles_cli.summary(gait, robot)  # gait.summary() with "styles": {label: score}
    if args.json:
        print(json.dumps(jsonable(summary, nonfinite=str)))  # strict JSON: no inf
    else:
        print_summary(gait)
        styles_cli.print_styles(summary)
        for label, path in (("saved", out), ("animation", args.html), ("figure", args.png)):
            if path:
                print(f"  {label:<17} {path}")
    ok = gait.success and (args.no_refine or gait.verified)
    return 0 if ok else EXIT_FAILED


def _views(gait: Gait, robot, args: argparse.Namespace) -> None:
    if not (args.html or args.png):
        return
    import viz

    if args.html:
        viz.export_html(gait, robot, args.html)
    if args.png:
        viz.snapshot_figure(gait, robot, path=args.png)


def cmd_show(args: argparse.Namespace) -> int:
    if args.html:
        inputs.output_file(args.html, "--html")
    gait = Gait.load(args.file)
    print(f"{args.file}: verified {_verdict(gait)}", file=sys.stderr)
    import viz

    # Serving blocks until Ctrl-C: the meshcat server ends with this process.
    viz.show(gait, html=args.html, open_browser=not args.no_browser, block=not args.html)
    return 0


def cmd_robots(args: argparse.Namespace) -> int:
    from gaitopt.robot import shipped_robots

    for name in shipped_robots():
        robot = load_robot(name)
        print(f"{name:<12} {robot.description.summary}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from gaitopt.styles import cli as styles_cli

    parser = inputs.Parser(prog="gaitopt", description="Walking gaits by trajectory optimization.")
    sub = parser.add_subparsers(dest="command", required=True)

    solve = sub.add_parser("solve", help="solve, verify and save one gait")
    _add_problem_arguments(solve)
    solve.add_argument(
        "--step-length", type=arg(inputs.positive, "--step-length"), default=0.5, help="TL (m)"
    )
    solve.add_argument(
        "--step-width",
        type=arg(inputs.number, "--step-width"),
        default=0.0,
        help="3D robots: W (m)",
    )
    solve.add_argument(
        "--turning",
        type=arg(inputs.number, "--turning"),
        default=0.0,
        help="3D robots: heading change per step (rad, + left); solves a two-step stride",
    )
    solve.add_argument(
        "--cost", default="effort", help="swing-angle, swing-velocity, constant or effort"
    )
    solve.add_argument("--friction", type=arg(inputs.positive, "--friction"), default=None)
    solve.add_argument("--torque-limit", type=arg(inputs.positive, "--torque-limit"), default=None)
    solve.add_argument(
        "--step-time",
        type=arg(inputs.step_time, "--step-time"),
        metavar="MIN,MAX",
        help="step-time bounds (s), as in sweep",
    )
    solve.add_argument(
        "--velocity-limit",
        type=arg(inputs.positive, "--velocity-limit"),
        default=None,
        help="joint velocity limit",
    )
    solve.add_argument(
        "--position-bound",
        action="append",
        default=[],
        metavar="NAME=MIN,MAX",
        help="override a coordinate's position bounds (repeat for several)",
    )
    solve.add_argument(
        "--step-time-guess", type=arg(inputs.positive, "--step-time-guess"), default=None
    )
    add_verification_arguments(solve)
    solve.add_argument("--out", type=Path, help="save the gait (.npz)")
    solve.add_argument("--html", type=Path, help="write a self-contained animation (HTML)")
    solve.add_argument("--png", type=Path, help="write the snapshot figure (PNG or SVG)")
    solve.add_argument("--json", action="store_true", help="print one JSON object")
    styles_cli.add_solve_arguments(solve)
    solve.set_defaults(func=cmd_solve)

    show = sub.add_parser("show", help="animate a saved gait in the browser")
    show.add_argument("file", type=Path)
    show.add_argument("--html", type=Path, help="write a self-contained HTML file instead")
    show.add_argument("--no-browser", action="store_true", help="only print the URL")
    show.set_defaults(func=cmd_show)

    robots = sub.add_parser("robots", help="list the shipped robots")
    robots.set_defaults(func=cmd_robots)

    _register_optional(sub)
    return parser


def _register_optional(sub) -> None:
    """Sub-commands that live in their own modules (each imports its heavy parts lazily)."""
    from gaitopt.library_cli import register_cli as register_library
    from gaitopt.study.cli import register_cli as register_study
    from gaitopt.styles.cli import register_cli as register_styles
    from gaitopt.sweep import register_cli as register_sweep
    from viz.studio import register_cli as register_studio

    register_sweep(sub)
    register_studio(sub)
    register_library(sub)
    register_study(sub)
    register_styles(sub)


def main(argv: list[str] | None = None) -> int:
    """Run one command; bad input is one line on stderr and exit status 2 (see the docstring)."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError, sqlite3.DatabaseError) as exc:  # RobotError, InputError, ...
        message = inputs.one_line(str(exc)) or type(exc).__name__
        print(f"gaitopt {args.command}: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"\ngaitopt {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
