"""``gaitopt library check|repair FILE``: find and salvage the damage in a gait library.

A thin layer over :func:`gaitopt.library.health.check_file` and
:func:`gaitopt.library.health.salvage`. ``check`` prints each problem (a few lines, whatever the
damage) and exits 1 if there is any (0 for a sound file); ``repair`` copies every readable gait
into a new file (``--out``, default ``FILE.repaired.sqlite``), says which ids it kept and what it
could not read, and exits 1 when it could keep nothing (then no file is written).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gaitopt import inputs
from gaitopt.cli.common import EXIT_FAILED
from gaitopt.library.health import check_file, id_ranges, salvage


def cmd_check(args: argparse.Namespace) -> int:
    problems = check_file(args.file, deep=not args.quick)
    for problem in problems:
        print(problem)
    print(f"{args.file}: {'sound' if not problems else f'{len(problems)} problem(s)'}")
    return EXIT_FAILED if problems else 0


def cmd_repair(args: argparse.Namespace) -> int:
    out = args.out or args.file.with_name(args.file.stem + ".repaired.sqlite")
    inputs.output_file(out, "--out")
    result = salvage(args.file, out)
    for problem in result.problems:
        print(f"lost: {problem}")
    if not result.copied:
        print(f"nothing salvaged from {args.file}: no readable gait; {out} not written")
        return EXIT_FAILED
    print(
        f"copied {len(result.copied)} readable gaits (ids {id_ranges(result.copied)}) from "
        f"{args.file} into {out}"
        + (f"; {len(result.problems)} problem(s) above" if result.problems else "")
    )
    return 0


def register(sub) -> None:
    p = sub.add_parser("library", help="check or salvage a gait library file")
    commands = p.add_subparsers(dest="library_command", required=True)
    check = commands.add_parser("check", help="list the problems of a library (exit 1 if any)")
    check.add_argument("file", type=Path)
    check.add_argument("--quick", action="store_true", help="SQLite's check only, not each gait")
    check.set_defaults(func=cmd_check)
    fix = commands.add_parser("repair", help="copy every readable gait into a new library")
    fix.add_argument("file", type=Path)
    fix.add_argument("--out", type=Path, help="the new library (default FILE.repaired.sqlite)")
    fix.set_defaults(func=cmd_repair)
