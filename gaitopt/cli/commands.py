"""``gaitopt``: the parser of every command, and one answer per run (see :mod:`gaitopt.cli`)."""

from __future__ import annotations

import argparse
import sqlite3
import sys
import warnings

from gaitopt import inputs
from gaitopt.cli import library, robots, show, solve, studio, study, styles, sweep
from gaitopt.cli.common import EXIT_INTERRUPTED, EXIT_USAGE, Parser

#: The commands, in the order ``gaitopt --help`` lists them; each module has ``register(sub)``.
COMMANDS = (solve, show, robots, sweep, studio, library, study, styles)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="gaitopt", description="Walking gaits by trajectory optimization.")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; bad input is one line on stderr and exit status 2 (see the docstring)."""
    warnings.formatwarning = _warning_line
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


def _warning_line(message, category, filename, lineno, line=None) -> str:
    """A warning as one line (e.g. placeholder URDF limits), not Python's file, line and source."""
    return f"gaitopt: warning: {message}\n"


if __name__ == "__main__":
    sys.exit(main())
