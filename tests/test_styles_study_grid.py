"""The study grid's six labels, one verified gait each, each showing the study's reason for it.

The library is the study grid (its four costs, its solver settings) at the fewest points that give
every label a candidate: TL 0.2 m for all four costs (swing-angle: saunter; swing-velocity: drag;
constant: shuffle; effort: a quick and a slow branch, skim and stagger) and TL 0.7 m for the
constant cost (lope). ``gaitopt palette --labels`` must give six distinct gaits, each with its own
label best by a margin >= 0.1, and each gait must show the study's stated reason for its label
when read straight from its trajectory by Pinocchio forward kinematics
(``bench/bench_palette.py``'s :func:`reason_failures`; the full grid: run that script).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from gaitopt.cli import main
from gaitopt.library.store import Library
from gaitopt.styles.ranking import entry_robot
from gaitopt.sweeps.grid import STUDY_COSTS, Grid
from gaitopt.sweeps.pipeline import sweep

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from bench_palette import LABELS, facts, reason_failures  # noqa: E402


@pytest.fixture(scope="module")
def grid_library(tmp_path_factory):
    path = tmp_path_factory.mktemp("grid") / "grid.sqlite"
    for grid in (
        Grid(step_length=(0.2,), cost=STUDY_COSTS),
        Grid(step_length=(0.7,), cost=("constant",)),
    ):
        report = sweep(grid, path, executor="serial", progress=False)
        assert report.n_verified == report.n_total, report.to_dict()
    return path


@pytest.mark.slow
def test_palette_labels_gives_six_gaits_each_showing_its_labels_reason(grid_library, capsys):
    code = main(["palette", str(grid_library), "--labels", ",".join(LABELS), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    palette = json.loads(out)
    assert palette["missing"] == []
    gaits = {g["label"]: g for g in palette["gaits"]}
    assert sorted(gaits) == sorted(LABELS)
    assert len({g["id"] for g in palette["gaits"]}) == 6
    with Library(grid_library) as lib:
        entries = {name: lib.get(g["id"]) for name, g in gaits.items()}
        assert all(e.verified for e in entries.values())
        seen = {name: facts(e.gait(), entry_robot(e)) for name, e in entries.items()}
    for name, g in gaits.items():
        assert g["score"] >= 0.5 and g["margin"] >= 0.1, g
        others = [f for n, f in seen.items() if n != name]
        assert reason_failures(name, seen[name], others) == [], (name, seen[name])
