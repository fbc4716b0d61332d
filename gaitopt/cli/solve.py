"""``gaitopt solve``: solve, verify and save one gait (a two-step stride with ``--turning``)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gaitopt import inputs
from gaitopt.cli import styles as styles_cli
from gaitopt.cli.common import (
    EXIT_FAILED,
    add_position_bound_argument,
    add_posture_arguments,
    add_structure_arguments,
    add_verbose_argument,
    add_verification_arguments,
    arg,
    parameters,
    posture_overrides,
    print_summary,
)
from gaitopt.cli.show import write_views
from gaitopt.model.posture import problem_options
from gaitopt.model.robot import load_robot
from gaitopt.results.gait import jsonable
from gaitopt.results.verify import Tolerance


def register(sub) -> None:
    p = sub.add_parser("solve", help="solve, verify and save one gait")
    p.add_argument("--robot", default="compass", help="shipped robot name or path to a robot.toml")
    p.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="robot parameter"
    )
    add_structure_arguments(p)
    p.add_argument(
        "--step-length", type=arg(inputs.positive, "--step-length"), default=0.5, help="TL (m)"
    )
    p.add_argument(
        "--step-width",
        type=arg(inputs.number, "--step-width"),
        default=0.0,
        help="3D robots: W (m)",
    )
    p.add_argument(
        "--turning",
        type=arg(inputs.number, "--turning"),
        default=0.0,
        help="3D robots: heading change per step (rad, + left); solves a two-step stride",
    )
    p.add_argument(
        "--cost", default="effort", help="swing-angle, swing-velocity, constant or effort"
    )
    p.add_argument("--friction", type=arg(inputs.limit, "--friction", "friction"), default=None)
    p.add_argument(
        "--torque-limit", type=arg(inputs.limit, "--torque-limit", "torque"), default=None
    )
    p.add_argument(
        "--step-time",
        type=arg(inputs.step_time, "--step-time"),
        metavar="MIN,MAX",
        help="step-time bounds (s), as in sweep",
    )
    p.add_argument(
        "--velocity-limit",
        type=arg(inputs.limit, "--velocity-limit", "velocity"),
        default=None,
        help="joint velocity limit",
    )
    add_position_bound_argument(p)
    add_posture_arguments(p)
    p.add_argument(
        "--step-time-guess", type=arg(inputs.limit, "--step-time-guess", "step_time"), default=None
    )
    add_verification_arguments(p)
    p.add_argument("--out", type=Path, help="save the gait (.npz)")
    p.add_argument("--html", type=Path, help="write a self-contained animation (HTML)")
    p.add_argument("--png", type=Path, help="write the snapshot figure (PNG or SVG)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_verbose_argument(p, "each solve and refinement round as it ends")
    styles_cli.add_solve_arguments(p)
    p.set_defaults(func=cmd_solve)


def cmd_solve(args: argparse.Namespace) -> int:
    from gaitopt.problem.formulation import GaitProblem
    from gaitopt.solving.mesh import Budget
    from gaitopt.solving.solver import GaitSolver, as_tolerance, solve_event

    tolerance = as_tolerance(args.tolerance)
    # Every output is checked before the solve: no work is done that cannot be kept.
    out = inputs.output_file(args.out, "--out", ".npz") if args.out else None
    if args.html:
        inputs.output_file(args.html, "--html")
    if args.png:
        inputs.output_file(args.png, "--png", allowed=(".png", ".svg"))
    posture = posture_overrides(args)
    robot = load_robot(args.robot, **parameters(args.param))
    problem = GaitProblem(
        robot,
        args.scheme,
        args.intervals,
        args.degree,
        impact_validity=args.impact_validity,
        **problem_options(posture),
    )
    args.cost = styles_cli.solve_cost(problem, args)  # --style / --effort: style cost terms
    solver = GaitSolver(problem)
    bounds = {}
    if args.step_time:
        bounds["step_time"] = args.step_time
    # Validate the whole request before any work is done.
    spec = solver.spec(
        args.step_length,
        args.cost,
        friction=args.friction,
        torque_limit=args.torque_limit,
        velocity_limit=args.velocity_limit,
        position_bounds=inputs.position_overrides(args.position_bound),
        step_width=args.step_width,
        posture=posture,
        **bounds,
    )
    if args.turning:  # a turning gait is a two-step stride: see gaitopt.solving.stride
        return solve_stride(solver, spec, args, tolerance, out)
    gait = solver.solve_spec(
        spec, step_time_guess=args.step_time_guess, tolerance=tolerance, coarse=True
    )
    progress = print_progress if args.verbose else None
    if progress:
        progress(solve_event(gait))  # solved before anyone listened
    if gait.success and not args.no_refine:  # finer meshes keep the problem's style terms
        gait = solver.refine(gait, tolerance, Budget(seconds=args.budget), progress=progress)
    if out:
        out = gait.save(out)
    write_views(gait, robot, args.html, args.png)
    # gait.summary() with "styles": {label: score} (verified gaits only) and --style's verdict
    summary = styles_cli.summary(gait, robot, getattr(args, "style", None))
    if args.json:
        print(json.dumps(jsonable(summary, nonfinite=str)))  # strict JSON: no inf
    else:
        print_summary(gait)
        styles_cli.print_styles(summary)
        for label, path in (("saved", out), ("animation", args.html), ("figure", args.png)):
            if path:
                print(f"  {label:<17} {path}")
    ok = gait.success and (args.no_refine or gait.verified)
    if summary.get("style") and not summary["style"]["met"]:
        reason = summary["style"]["reason"]  # one line on stderr (and "style" in the JSON)
        print(f"gaitopt solve: --style {args.style} missed: {reason}", file=sys.stderr)
        ok = False
    return 0 if ok else EXIT_FAILED


def print_progress(event) -> None:
    """``--verbose``: one line on stderr per finished solve and refinement round (the events of
    :mod:`gaitopt.solving.progress`; IPOPT's iterations are not asked for)."""
    from gaitopt.solving.progress import Finished

    if isinstance(event, Finished):
        print(progress_line(event), file=sys.stderr, flush=True)


def progress_line(event) -> str:
    """A solve or a refinement round in one line: mesh, IPOPT iterations, time, state error."""
    from gaitopt.solving.progress import RefinementRound

    what = "stride " if event.stride else ""
    what += f"round {event.round}" if isinstance(event, RefinementRound) else "solve"
    line = (
        f"{what}: {event.intervals} intervals of degree {event.degree}, "
        f"{event.iterations} IPOPT iterations, {event.seconds:.2f} s"
    )
    if not event.success:
        return f"{line}, did not converge ({event.status})"
    if event.max_state_error is not None:
        line += f", state error {event.max_state_error:.3g}"
    if getattr(event, "smoothing", 0.0):
        line += f", smoothing {event.smoothing:g}"
    return line + (", verified" if event.verified else "")


def solve_stride(solver, spec, args, tolerance: Tolerance, out) -> int:
    """``gaitopt solve --turning PSI``: solve and verify a stride, save its steps as
    ``OUT.A.npz`` and ``OUT.B.npz`` (each an ordinary gait file), print them; exit status 0 if
    verified (or solved, with ``--no-refine``), else 1."""
    from gaitopt.solving.mesh import Budget
    from gaitopt.solving.progress import listening
    from gaitopt.solving.stride import StrideSolver, _turning

    _turning(solver.problem.robot, args.turning)  # refused before any solve
    with listening(print_progress if args.verbose else None):
        stride = StrideSolver(solver).solve_spec(
            spec,
            args.turning,
            refine=not args.no_refine,
            tolerance=tolerance,
            budget=Budget(seconds=args.budget),
        )
    saved = []
    if out:
        stem = str(out)[: -len(".npz")] if str(out).endswith(".npz") else str(out)
        saved = [g.save(f"{stem}.{name}.npz") for name, g in zip("AB", stride.steps, strict=True)]
    write_views(stride.steps, solver.problem.robot, args.html, args.png)  # both steps, in turn
    if args.json:
        summary = {**stride.verification, "turning": stride.turning, "success": stride.success}
        summary["steps"] = [g.summary() for g in stride.steps]
        print(json.dumps(jsonable(summary, nonfinite=str)))
    else:
        links = stride.verification.get("link_errors", {})
        print(
            f"stride turning {stride.turning:g} rad per step: heading change "
            f"{stride.heading_change:.6g} rad, {stride.iterations} iterations, "
            f"{stride.solve_seconds:.3g} s, verified {stride.verified}; link errors "
            + ", ".join(f"{k[0]}->{k[1]} {v:.3g}" for k, v in links.items())
        )
        for name, gait in zip("AB", stride.steps, strict=True):
            print(f"step {name}: ", end="")
            print_summary(gait)
        for path in saved:
            print(f"  saved             {path}")
        for label, path in (("animation", args.html), ("figure", args.png)):
            if path:
                print(f"  {label:<17} {path}")
    ok = stride.success and (args.no_refine or bool(stride.verified))
    return 0 if ok else EXIT_FAILED
