"""The ``gaitopt`` command line: solve one gait, sweep a library, show a gait, run the studio.

Bad input (unknown robot, cost or scheme, a step the legs cannot reach, a missing file) is reported
in one line naming the problem and the valid choices, with exit status 2, before anything is
solved. A solve that fails is still a result: it is printed (and saved with ``--out``) and the exit
status is 1.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gaitopt.gait import Gait, jsonable
from gaitopt.robot import RobotError, load_robot
from gaitopt.transcription import SCHEMES

EXIT_FAILED, EXIT_USAGE = 1, 2
#: A verified state error above this earns a hint to refine the mesh.
COARSE = 1e-2


def _parameters(items: list[str]) -> dict[str, float]:
    """``["leg_length=1.2", ...]`` as a dict, with a clear error for a malformed item."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            out[name.strip()] = float(value)
        except ValueError:
            raise RobotError(f"--param expects NAME=NUMBER, got {item!r}") from None
    return out


def _add_problem_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", default="compass", help="shipped robot name or path to a robot.toml")
    p.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="robot parameter"
    )
    p.add_argument("--scheme", default="lgr", choices=list(SCHEMES))
    p.add_argument("--intervals", type=int, default=None, help="collocation intervals")
    p.add_argument("--degree", type=int, default=4, help="LGR polynomial degree")
    p.add_argument(
        "--impact-validity",
        action="store_true",
        help="require a valid impact (normal impulse >= 0, trailing foot lifts off)",
    )


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def print_summary(gait: Gait) -> None:
    s = gait.summary()
    print(f"{s['robot']} step {s['step_length']:.3f} m, cost {s['cost_name']} ({s['scheme']})")
    print(f"  success           {s['success']}  ({s['status']}, {s['iterations']} iterations)")
    for key in ("cost", "step_time", "speed", "solve_seconds"):
        print(f"  {key:<17} {_fmt(s[key])}")
    print("  verification")
    for key in (
        "max_state_error",
        "max_position_error",
        "periodicity_error",
        "max_violation",
        "impact_valid",
    ):
        print(f"    {key:<18} {_fmt(s[key])}")
    error = s["max_state_error"]
    if error is not None and error > COARSE:
        print(
            f"  note: the mesh is coarse for this gait (state error {error:.1e}); "
            "re-solve with --refine 1e-4 (slow steps need far finer meshes than fast ones)"
        )


def cmd_solve(args: argparse.Namespace) -> int:
    from gaitopt.problem import GaitProblem
    from gaitopt.solver import GaitSolver, refine

    robot = load_robot(args.robot, **_parameters(args.param))
    problem = GaitProblem(
        robot, args.scheme, args.intervals, args.degree, impact_validity=args.impact_validity
    )
    solver = GaitSolver(problem)
    bounds = {}
    if args.step_time:
        bounds["step_time"] = tuple(args.step_time)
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
    gait = solver.solve_spec(spec, step_time_guess=args.step_time_guess)
    if args.refine:
        gait = refine(gait, robot, tolerance=args.refine)
    if args.out:
        gait.save(args.out)
    _views(gait, robot, args)
    if args.json:
        print(json.dumps(jsonable(gait.summary(), nonfinite=str)))  # strict JSON: no inf
    else:
        print_summary(gait)
        if args.out:
            print(f"  saved             {args.out}")
    return 0 if gait.success else EXIT_FAILED


def _views(gait: Gait, robot, args: argparse.Namespace) -> None:
    if not (args.html or args.png):
        return
    import viz

    if args.html:
        viz.export_html(gait, robot, args.html)
    if args.png:
        viz.snapshot_figure(gait, robot, path=args.png)


def cmd_show(args: argparse.Namespace) -> int:
    import viz

    gait = Gait.load(args.file)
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
    parser = argparse.ArgumentParser(
        prog="gaitopt", description="Walking gaits by trajectory optimization."
    )
    sub = parser.add_subparsers(dest="command", required=True)

    solve = sub.add_parser("solve", help="solve, verify and save one gait")
    _add_problem_arguments(solve)
    solve.add_argument("--step-length", type=float, default=0.5, help="TL in metres")
    solve.add_argument("--step-width", type=float, default=0.0, help="3D robots: W in metres")
    solve.add_argument(
        "--cost", default="effort", help="swing-angle, swing-velocity, constant or effort"
    )
    solve.add_argument("--friction", type=float, default=None)
    solve.add_argument("--torque-limit", type=float, default=None)
    solve.add_argument("--step-time", type=float, nargs=2, metavar=("MIN", "MAX"))
    solve.add_argument("--velocity-limit", type=float, default=None, help="joint velocity limit")
    solve.add_argument(
        "--position-bound",
        action="append",
        default=[],
        metavar="NAME=MIN,MAX",
        help="override a coordinate's position bounds (repeat for several)",
    )
    solve.add_argument("--step-time-guess", type=float, default=None)
    solve.add_argument(
        "--refine", type=float, default=None, metavar="TOL", help="refine the mesh to TOL"
    )
    solve.add_argument("--out", type=Path, help="save the gait (.npz)")
    solve.add_argument("--html", type=Path, help="write a self-contained animation (HTML)")
    solve.add_argument("--png", type=Path, help="write the snapshot figure (PNG or SVG)")
    solve.add_argument("--json", action="store_true", help="print one JSON object")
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
    from gaitopt.sweep import register_cli as register_sweep
    from viz.studio import register_cli as register_studio

    register_sweep(sub)
    register_studio(sub)


def main(argv: list[str] | None = None) -> int:
    from gaitopt.solver import GaitError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (RobotError, GaitError, FileNotFoundError, ValueError) as exc:
        print(f"gaitopt {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
