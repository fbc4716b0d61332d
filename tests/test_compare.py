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


def test_design_styles_volume_is_the_hull_of_the_standardized_principal_components(tmp_path):
    """Hand-made compass gaits (two knobs, several step lengths and tempi) in a library: the
    knobs and step lengths that walk are the verified entries', and the style volume equals the
    convex hull of scikit-learn's PCA of the standardized descriptors (computed here directly)."""
    from library_fixtures import compass_gait
    from scipy.spatial import ConvexHull
    from sklearn.decomposition import PCA
    from sklearn.preprocessing import StandardScaler

    from gaitopt import load_robot
    from gaitopt.compare import design_styles, knob_name, styles_table
    from gaitopt.styles.descriptors import DESCRIPTORS, gait_descriptors
    from gaitopt.styles.synthesis import RECIPES

    compass = load_robot("compass")
    path = tmp_path / "styles.sqlite"
    drag = dict(RECIPES["drag"])
    with Library(path, create=True, derive=gait_descriptors) as lib:
        for n, (step, time) in enumerate([(0.3, 0.5), (0.4, 0.7), (0.5, 0.6), (0.6, 0.9)]):
            for cost in ({"effort": 1.0}, drag):
                gait = compass_gait(step_length=step, step_time=time + 0.05 * len(cost), cost=cost)
                gait.verification = {"verified": not (n == 3 and cost is drag)}
                lib.add(gait, compass)
        entries = [e for e in lib.query() if e.verified]
    (row,) = design_styles(path)
    assert knob_name(drag) == "drag" and knob_name({"effort": 1.0}) == "effort"
    assert row.walks == {"drag": [0.3, 0.4, 0.5], "effort": [0.3, 0.4, 0.5, 0.6]}
    assert row.tried["drag"] == [0.3, 0.4, 0.5, 0.6] and row.gaits == len(entries) == 7
    values = np.array([[e.descriptors[k] for k in DESCRIPTORS] for e in entries])
    values = values[:, values.std(axis=0) > 1e-9 * (1 + np.abs(values.mean(axis=0)))]
    z = StandardScaler().fit_transform(values)
    projected = PCA(n_components=3).fit_transform(z)
    assert row.volume == pytest.approx(ConvexHull(projected).volume, rel=1e-9)
    assert row.variance == pytest.approx(np.trace(np.cov(z.T)), rel=1e-9)
    assert "drag 3/4 [0.30..0.50]" in styles_table([row])
    # the per-knob comparison names a recipe by its label too, as the styles table does
    ranges = {r.cost: r for r in design_comparison(path)}
    assert set(ranges) == {"drag", "effort"}
    assert ranges["drag"].solved == [0.3, 0.4, 0.5] and ranges["drag"].points[-1] == 0.6
