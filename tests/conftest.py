"""Fixtures shared by several test files."""

import pytest

import gaitopt


@pytest.fixture(scope="session")
def bolt():
    """ODRI Bolt from example-robot-data (loaded once: its URDF, meshes and dynamics)."""
    return gaitopt.load_robot("bolt")


@pytest.fixture
def no_solve(monkeypatch):
    """Validation must finish before a solve: the solver and the sweep's pipeline raise
    ``cli_runner.ReachedSolve`` (``cli_runner.run`` reports it as the status "solve")."""
    from cli_runner import refuse_solves

    refuse_solves(monkeypatch)
