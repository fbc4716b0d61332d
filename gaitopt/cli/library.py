"""``gaitopt library check|repair FILE``: find and salvage the damage in a gait library.

A thin layer over :func:`gaitopt.library.health.check_file` and :func:`gaitopt.library.health.repair`. ``check``
prints one problem per line and exits 1 if there is any (0 for a sound file); ``repair`` copies
every readable gait into a new file (``--out``, default ``FILE.repaired.sqlite``) and says how many
it kept and how many it could not read.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gaitopt import inputs
from gaitopt.library.health import check_file, repair


def cmd_check(args: argparse.Namespace) -> int:
    problems = check_file(args.file, deep=not args.quick)
    for problem in problems:
        print(problem)
    print(f"{args.file}: {'sound' if not problems else f'{len(problems)} problem(s)'}")
    return 1 if problems else 0


def cmd_repair(args: argparse.Namespace) -> int:
    out = args.out or args.file.with_name(args.file.stem + ".repaired.sqlite")
    inputs.output_file(out, "--out")
    copied, problems = repair(args.file, out)
    for problem in problems:
        print(f"lost: {problem}")
    print(f"copied {copied} readable gaits from {args.file} into {out}; {len(problems)} lost")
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
