"""What every command shares: exit codes, the one-line parser, common options and the gait summary."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

from gaitopt import inputs
from gaitopt.problem.transcription import SCHEMES
from gaitopt.results.gait import Gait

EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 1, 2, 130


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (no usage block): ``prog: error: ...``."""

    def error(self, message: str):  # noqa: D102 - argparse's hook
        self.exit(2, f"{self.prog}: error: {inputs.one_line(message)} (see {self.prog} --help)\n")


def arg(check: Callable[..., Any], name: str, *extra: Any) -> Callable[[str], Any]:
    """An :mod:`gaitopt.inputs` check as an ``argparse`` type: a refused value is a one-line
    usage error (exit 2)."""

    def parse(text: str) -> Any:
        try:
            return check(text, name, *extra)
        except inputs.InputError as exc:  # argparse puts "argument NAME: " in front
            message = str(exc).removeprefix(f"{name} ")
            raise argparse.ArgumentTypeError(message) from None

    parse.__name__ = name  # argparse names the type in some messages
    return parse


def parameters(items: list[str]) -> dict[str, float]:
    """``["leg_length=1.2", ...]`` as a dict, with a clear error for a malformed item."""
    out = {}
    for item in items:
        name, value = inputs.assignment(item, "--param")
        out[name] = inputs.number(value, f"--param {name}")
    return out


def add_structure_arguments(p: argparse.ArgumentParser) -> None:
    """--scheme, --intervals, --degree and --impact-validity: what is built, not what is solved."""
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


def add_position_bound_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--position-bound",
        action="append",
        default=[],
        metavar="NAME=MIN,MAX",
        help="override a coordinate's position bounds (repeat for several)",
    )


def add_posture_arguments(p: argparse.ArgumentParser) -> None:
    """--tilt, --yaw, --height, --swing-height, --posture-weight, --acceleration-weight: the robot's
    ``[posture]`` overridden (see gaitopt.model.posture)."""
    group = p.add_argument_group("posture (overrides the robot's [posture])")
    group.add_argument(
        "--tilt", default=None, metavar="DEG", help="free-flyers: largest base tilt (default 20)"
    )
    group.add_argument(
        "--yaw",
        default=None,
        metavar="DEG",
        help="free-flyers: largest base heading from the walking direction (default 20)",
    )
    group.add_argument(
        "--height",
        type=arg(inputs.pair, "--height"),
        default=None,
        metavar="MIN,MAX",
        help="base height bounds, m (the base_z coordinate's)",
    )
    group.add_argument(
        "--swing-height",
        default=None,
        metavar="M",
        help="highest the swing foot may rise above the ground, m (default a third of the leg "
        "beyond the compass's joints, else none; inf lifts it)",
    )
    group.add_argument(
        "--posture-weight",
        default=None,
        metavar="W",
        help="weight of the distance to the nominal pose (default 1e-3 beyond the compass's "
        "joints, else 0)",
    )
    group.add_argument(
        "--acceleration-weight",
        default=None,
        metavar="W",
        help="weight of the squared accelerations (default beyond the compass's joints: 1e-6 "
        "with effort in the cost, 1e-4 without)",
    )


def posture_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The posture options given, checked (one line naming the option, before any solve)."""
    from gaitopt.model.description import check_posture

    given = {
        "tilt": args.tilt,
        "yaw": args.yaw,
        "weight": args.posture_weight,
        "acceleration": args.acceleration_weight,
        "swing_height": args.swing_height,
    }
    given = {k: v for k, v in given.items() if v is not None}
    names = {
        "weight": "--posture-weight",
        "acceleration": "--acceleration-weight",
        "swing_height": "--swing-height",
    }
    out = {k: float(v) for k, v in vars(check_posture(given, "--", names)).items() if v is not None}
    if args.height is not None:
        out["height"] = args.height
    return out


def add_verification_arguments(p: argparse.ArgumentParser) -> None:
    """--tolerance, --no-refine and --budget, the same for every command that solves."""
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
    p.add_argument(
        "--budget",
        type=arg(inputs.positive, "--budget"),
        default=None,
        metavar="SECONDS",
        help="also stop refining a gait after this wall time (by default refinement is bounded "
        "by its rounds and mesh sizes only, so a result does not depend on the machine's load)",
    )


def add_verbose_argument(p: argparse.ArgumentParser, what: str) -> None:
    """``--verbose`` of a command whose progress lines it turns on (``what``). Its default stays
    the top-level flag's (:mod:`gaitopt.cli.commands`), so ``gaitopt --verbose CMD`` works too;
    the libraries' log output comes with it."""
    p.add_argument(
        "--verbose",
        action="store_true",
        default=argparse.SUPPRESS,
        help=f"print {what} (on stderr), and the libraries' log output",
    )


def figure_formats() -> list[str]:
    """The file suffixes matplotlib can write (a figure's name is checked before any work)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return [f".{ext}" for ext in FigureCanvasBase.get_supported_filetypes()]


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def print_summary(gait: Gait) -> None:
    """A gait's result, verification and mesh, one fact per line."""
    s = gait.summary()
    print(f"{s['robot']} step {s['step_length']:.3f} m, cost {s['cost_name']} ({s['scheme']})")
    iterations = f"{s['iterations']} iterations"
    if s.get("total_iterations") not in (None, s["iterations"]):
        iterations += f" on the final mesh, {s['total_iterations']} in all"
    print(f"  success           {s['success']}  ({s['status']}, {iterations})")
    for key in ("cost", "step_time", "speed"):
        print(f"  {key:<17} {_fmt(s[key])}")
    seconds = f"{_fmt(s['solve_seconds'])} (IPOPT on the final mesh"
    if s.get("total_solve_seconds") not in (None, s["solve_seconds"]):
        seconds += f", {_fmt(s['total_solve_seconds'])} in all solves"
    print(f"  solve_seconds     {seconds})")
    if s.get("wall_seconds") is not None:
        print(f"  wall_seconds      {_fmt(s['wall_seconds'])} (builds, solves and verification)")
    if s.get("refinement_stopped"):
        rounds = s.get("refinement_rounds")
        print(f"  refinement        {rounds} rounds, stopped: {s['refinement_stopped']}")
    print(f"  verified          {verdict(gait)}")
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
    print_plausibility(s)


def print_plausibility(s: dict) -> None:
    """The summary's plausibility facts (gaitopt.results.plausibility), if it has them."""
    if s.get("stance_slip") is None:
        return  # a gait file from before they were reported
    tilt = "" if s.get("max_tilt_deg") is None else f"base tilt {s['max_tilt_deg']:.3g} deg, "
    print(
        f"  plausibility      {tilt}swing foot peak {s['swing_peak_height']:.3g} m "
        f"(leg {s['leg_length']:.3g} m), stance slip {s['stance_slip']:.2g} m"
    )
    for bound in s.get("active_bounds") or ["no bound active"]:
        print(f"    {bound}")


def verdict(gait: Gait) -> str:
    """Whether the gait is verified, in words."""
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
