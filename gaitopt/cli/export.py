"""``gaitopt export``: a gait's trajectories as CSV, MATLAB ``.mat`` or JSON (see
:mod:`gaitopt.results.export`), from a gait file, a stride's two step files, or a library entry.

Everything is checked before anything is written: the format, the output's directory, the gait
file or the library and its id; bad input is one line and exit status 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gaitopt import inputs
from gaitopt.cli.common import arg
from gaitopt.results.export import FORMATS, MAX_SAMPLES, SAMPLES, export, format_of
from gaitopt.results.gait import Gait
from gaitopt.results.stride import Stride


def register(sub) -> None:
    p = sub.add_parser("export", help="write a gait's trajectories as CSV, MATLAB .mat or JSON")
    p.add_argument(
        "source",
        metavar="GAIT_OR_LIBRARY_ID",
        help="a gait file (.gait.npz), the --out name of a stride solved with --turning (its "
        ".A.npz and .B.npz steps), or LIBRARY:ID for a library's gait (a stride's step: both)",
    )
    p.add_argument(
        "--format", choices=FORMATS, help="csv, mat or json (default: --out's suffix, else csv)"
    )
    p.add_argument("--out", type=Path, help="the file to write (default: beside the source)")
    p.add_argument(
        "--robot",
        metavar="ROBOT_TOML",
        help="the robot.toml the gait was solved with (default: the copy the gait file carries)",
    )
    p.add_argument(
        "--samples",
        type=arg(inputs.integer, "--samples", range(2, MAX_SAMPLES + 1)),
        default=SAMPLES,
        metavar="N",
        help=f"uniform time samples per step, both ends included (default {SAMPLES})",
    )
    p.set_defaults(func=cmd_export)


def cmd_export(args: argparse.Namespace) -> int:
    fmt = args.format or (format_of(args.out) if args.out else "csv")
    if args.out:  # checked before the source is even read
        format_of(args.out, fmt)
        inputs.output_file(args.out, "--out")
    source, stem = load_source(args.source)
    out = args.out or inputs.output_file(stem.with_name(f"{stem.name}.{fmt}"), "--out")
    path = export(source, out, fmt, samples=args.samples, robot=args.robot)
    steps = len(source.steps) if isinstance(source, Stride) else 1
    points = len(source.steps[0].times if isinstance(source, Stride) else source.times)
    print(
        f"wrote {path} ({fmt}): {steps} step{'s' * (steps > 1)}, {points} collocation points "
        f"and {args.samples} uniform samples per step"
    )
    return 0


def load_source(text: str) -> tuple[Gait | Stride, Path]:
    """What ``text`` names, and the stem of the default output beside it: a gait file, a
    stride's ``--out`` name (``NAME.A.npz`` and ``NAME.B.npz`` exist), or ``LIBRARY:ID``."""
    path = Path(text)
    if path.is_file():
        return Gait.load(path), path.with_suffix("") if path.suffix == ".npz" else path
    stem = path.with_suffix("") if path.suffix == ".npz" else path
    steps = [stem.with_name(f"{stem.name}.{label}.npz") for label in "AB"]
    if all(step.is_file() for step in steps):
        return _stride_of(*(Gait.load(step) for step in steps)), stem
    library, sep, key = text.rpartition(":")
    if sep and library:
        return _library_gait(Path(library), key)
    raise inputs.InputError(
        f"no gait file {text} (nor {steps[0].name} and {steps[1].name}); give a .gait.npz file "
        "or LIBRARY:ID"
    )


def _library_gait(path: Path, key: str) -> tuple[Gait | Stride, Path]:
    """Entry ``key`` of the library at ``path`` (both steps if it is a stride's)."""
    from gaitopt.library.store import Library

    gait_id = inputs.integer(key, f"library id in {path}:{key}", range(1, 2**63))
    if not path.is_file():
        raise inputs.InputError(f"no gait library file at {path}")
    with Library(path) as library:
        try:
            entry = library.get(gait_id)
        except KeyError:
            raise inputs.InputError(
                f"no gait with id {gait_id} in {path} (it holds {len(library)} gaits)"
            ) from None
        source = entry.stride() if entry.summary.get("stride") else entry.gait()
    return source, path.with_name(f"{path.stem}-{gait_id}")


def _stride_of(a: Gait, b: Gait) -> Stride:
    """The stride whose steps ``gaitopt solve --turning`` saved as two files. The files keep each
    step's own verification, not the links between them (a library entry keeps those)."""
    verdict = {"verified": bool(a.verified and b.verified), "from": "the steps' files"}
    return Stride.of_steps(a, b, verdict)
