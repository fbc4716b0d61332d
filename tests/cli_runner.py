"""Running ``gaitopt`` in-process for tests: the exit status and both outputs, with solves that
stop at the solver's door (see the ``no_solve`` fixture in ``conftest.py``)."""

from __future__ import annotations

import contextlib
import io

from gaitopt import cli


class ReachedSolve(Exception):
    """Raised by the stand-in solver: the input passed every check."""


def refuse_solves(monkeypatch) -> None:
    """Make the solver's entry points and the sweep's pipeline raise :class:`ReachedSolve`."""
    from gaitopt.solving import solver
    from gaitopt.sweeps import pipeline

    def refuse(*args, **kwargs):
        raise ReachedSolve

    monkeypatch.setattr(solver.GaitSolver, "solve_spec", refuse)
    monkeypatch.setattr(solver.GaitSolver, "solve", refuse)
    monkeypatch.setattr(pipeline, "_pipeline", refuse)


def run(argv: list[str]) -> tuple[object, str, str]:
    """``gaitopt ARGV``: (exit status, or "solve" if a solve was reached; stdout; stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code: object = cli.main(argv)
        except SystemExit as exc:
            code = exc.code
        except ReachedSolve:
            code = "solve"
    return code, out.getvalue(), err.getvalue()
