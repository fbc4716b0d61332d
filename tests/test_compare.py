"""The design comparison reads the feasible range and descriptor spread off a library."""

import numpy as np
import pytest

from gaitopt.compare import comparison_table, design_comparison
from gaitopt.library.store import Library
from gaitopt.sweeps.pipeline import Grid, sweep


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    path = tmp_path_factory.mktemp("compare") / "gaits.sqlite"
    grid = Grid(robot="compass", step_length=(0.3, 0.5), cost=("effort",), intervals=6)
    sweep(grid, path, executor="serial", progress=False)
    return path


def test_ranges_and_spreads_match_the_library(library):
    (row,) = design_comparison(library)
    with Library(library) as lib:
        solved = [e for e in lib.query() if e.verified]
    assert solved, "the refined sweep stores verified gaits"
    assert row.robot == "compass" and row.cost == "effort"
    assert row.solved == sorted({e.spec.step_length for e in solved})
    assert row.feasible_range == (min(row.solved), max(row.solved))
    times = [e.metrics["step_time"] for e in solved]
    assert row.spread["step_time"] == (min(times), max(times))
    assert row.spread["lateral_sway"] == (0.0, 0.0)  # a planar walker cannot sway
    table = comparison_table([row])
    assert "compass" in table and "step_time" in table
    assert np.isfinite(row.spread["rms_torque"]).all()


def test_unknown_robot_filter_gives_nothing(library):
    assert design_comparison(library, ["bolt"]) == []


def test_a_design_walks_only_where_a_gait_is_verified(tmp_path):
    """Coarse gaits (no refinement) are solved but mostly not verified: they are listed apart and
    left out of the descriptor spread."""
    path = tmp_path / "coarse.sqlite"
    grid = Grid(robot="compass", step_length=(0.3, 0.4, 0.5), cost=("effort",), intervals=6)
    sweep(grid, path, executor="serial", refine=False)
    (row,) = design_comparison(path)
    with Library(path) as lib:
        entries = [e for e in lib.query() if e.success]
    verified = sorted({e.spec.step_length for e in entries if e.verified})
    assert row.solved == verified
    assert row.unverified == sorted({e.spec.step_length for e in entries} - set(verified))
    assert row.unverified, "a 6-interval coarse compass gait misses the default tolerance"
    times = [e.metrics["step_time"] for e in entries if e.verified]
    assert row.spread.get("step_time") == ((min(times), max(times)) if times else None)
    assert f"{len(row.unverified):>11}" in comparison_table([row])
