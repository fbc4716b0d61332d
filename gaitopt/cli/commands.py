"""``gaitopt``: the parser of every command, and one answer per run (see :mod:`gaitopt.cli`)."""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sqlite3
import sys
import warnings
from collections.abc import Iterator

from gaitopt import inputs
from gaitopt.cli import export, library, robots, show, solve, studio, study, styles, sweep
from gaitopt.cli.common import EXIT_USAGE, Parser
from gaitopt.lifetime import exit_status, interrupt_on_signals

#: The commands, in the order ``gaitopt --help`` lists them; each module has ``register(sub)``.
COMMANDS = (solve, show, export, robots, sweep, studio, library, study, styles)
#: The shell's status for output that went to a closed pipe (``gaitopt ... | head``): 128 + SIGPIPE.
EXIT_PIPE = 141


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="gaitopt", description="Walking gaits by trajectory optimization.")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.register(sub)
    _add_verbose(parser, top=True)
    return parser


def _add_verbose(parser: argparse.ArgumentParser, top: bool = False) -> None:
    """``--verbose`` on every (sub)command, so it may come anywhere on the line (a command that
    has its own, like ``solve`` and ``sweep`` whose progress lines it also turns on, keeps it)."""
    if "--verbose" not in parser._option_string_actions:
        parser.add_argument(
            "--verbose",
            action="store_true",
            default=False if top else argparse.SUPPRESS,
            help="also show the log output of the libraries gaitopt uses (urdfdom, trimesh, ...)",
        )
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in dict.fromkeys(action.choices.values()):  # aliases share a parser
                _add_verbose(child)


def main(argv: list[str] | None = None) -> int:
    """Run one command; bad input is one line on stderr and exit status 2 (see the docstring)."""
    warnings.formatwarning = _warning_line
    args = build_parser().parse_args(argv)
    with interrupt_on_signals(), _third_party_logs(args.verbose), _warnings_in_one_line(args):
        try:
            code = args.func(args)
            sys.stdout.flush()  # a closed pipe shows here, not in Python's flush at exit
            return code
        except BrokenPipeError:  # the reader went away (`gaitopt ... | head`): end quietly
            _silence_stdout()
            return EXIT_PIPE
        except (ValueError, OSError, sqlite3.DatabaseError) as exc:  # RobotError, InputError, ...
            message = inputs.one_line(str(exc)) or type(exc).__name__
            print(f"gaitopt {args.command}: error: {message}", file=sys.stderr)
            return EXIT_USAGE
        except KeyboardInterrupt as stop:  # Ctrl-C or SIGTERM (see gaitopt.lifetime)
            print(f"\ngaitopt {args.command}: interrupted", file=sys.stderr)
            return exit_status(stop)


@contextlib.contextmanager
def _third_party_logs(verbose: bool) -> Iterator[None]:
    """The libraries' log records (trimesh, yourdfpy, urdfdom's captured output) shown only with
    ``--verbose``; without a handler of its own, Python prints their warnings on stderr."""
    root = logging.getLogger()
    handler: logging.Handler = (
        logging.StreamHandler(sys.stderr) if verbose else logging.NullHandler()
    )
    handler.setFormatter(logging.Formatter("%(name)s: %(message)s"))
    level = root.level
    root.addHandler(handler)
    if verbose:
        root.setLevel(logging.INFO)
    try:
        yield
    finally:
        root.removeHandler(handler)
        root.setLevel(level)


@contextlib.contextmanager
def _warnings_in_one_line(args: argparse.Namespace) -> Iterator[None]:
    """gaitopt's own warnings (a damaged gait a reader skipped) as ``gaitopt CMD: warning: ...``."""
    from gaitopt.library.store import DamagedGaitWarning

    with warnings.catch_warnings():
        original = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None) -> None:
            if not issubclass(category, DamagedGaitWarning):
                return original(message, category, filename, lineno, file, line)
            text = inputs.one_line(str(message))
            print(f"gaitopt {args.command}: warning: {text}", file=sys.stderr)

        warnings.showwarning = show
        yield


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that Python's flush at exit does not fail again."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def _warning_line(message, category, filename, lineno, line=None) -> str:
    """A warning as one line (e.g. placeholder URDF limits), not Python's file, line and source."""
    return f"gaitopt: warning: {message}\n"


if __name__ == "__main__":
    sys.exit(main())
