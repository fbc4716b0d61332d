"""Fixtures shared by several test files."""

import pytest

import gaitopt


@pytest.fixture(scope="session")
def bolt():
    """ODRI Bolt from example-robot-data (loaded once: its URDF, meshes and dynamics)."""
    return gaitopt.load_robot("bolt")


@pytest.fixture(scope="session")
def rendered_study(tmp_path_factory):
    """A viewer study of three hand-made gaits (animations, no videos), rendered once: tests copy
    it (``study_fixtures.redesign``) rather than render their own."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from study_fixtures import make_study

    return make_study(tmp_path_factory.mktemp("rendered"))[0]


@pytest.fixture
def no_solve(monkeypatch):
    """Validation must finish before a solve: the solver and the sweep's pipeline raise
    ``cli_runner.ReachedSolve`` (``cli_runner.run`` reports it as the status "solve")."""
    from cli_runner import refuse_solves

    refuse_solves(monkeypatch)


#: Test files whose tests are independent scripts, spread over xdist's workers one by one.
SPREAD = {"test_examples"}


def pytest_collection_modifyitems(items):
    """Under ``pytest -n 2 --dist loadgroup`` (CI's slow cases) every other file's tests share
    one worker, so a module fixture (a sweep solved once for the file) is not solved twice; the
    examples, the longest file, spread over both workers. Without xdist the mark does nothing."""
    for item in items:
        module = item.module.__name__
        if module not in SPREAD:
            item.add_marker(pytest.mark.xdist_group(module))
