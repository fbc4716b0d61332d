"""The ``gaitopt`` command line: one small module per command, each a thin layer over the Python API.

Bad input (unknown robot, cost or scheme, a step the legs cannot reach, a missing file) is reported
in one line naming the problem and the valid choices, with exit status 2, before anything is
solved and before any output is attempted (output directories must exist). A solve that fails is
still a result: it is printed (and saved with ``--out``) and the exit status is 1. Ctrl-C ends a
command with status 130 and SIGTERM with 143 (a sweep first says what it kept); output into a
closed pipe ends quietly with 141. Every option has one syntax in every
command (e.g. ``--step-time MIN,MAX``); the checks live in :mod:`gaitopt.inputs`.

``argparse`` lives only in this package; nothing below it imports the command line.
"""

from gaitopt._compat import lazy_exports
from gaitopt.cli.commands import build_parser, main

__all__ = ["build_parser", "main"]
__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "EXIT_FAILED": "common",
        "EXIT_USAGE": "common",
        "EXIT_INTERRUPTED": "common",
        "print_summary": "common",
        "add_verification_arguments": "common",
    },
)
