"""Fixtures shared by several test files."""

import pytest

import gaitopt


@pytest.fixture(scope="session")
def bolt():
    """ODRI Bolt from example-robot-data (loaded once: its URDF, meshes and dynamics)."""
    return gaitopt.load_robot("bolt")
