"""Gaits made to a style, and the styles/palette commands on a small library of verified gaits.

One problem (compass, LGR 20 × 4, style terms registered) is built for the module; effort gaits at
20 intervals verify at these step lengths, and so do the recipes' gaits tested here (the slow
styles, stagger and saunter, at 40).
"""

from __future__ import annotations

import json
import math

import pytest

from gaitopt.cli import main
from gaitopt.library.store import Library
from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving.solver import GaitSolver
from gaitopt.styles import synthesis
from gaitopt.styles.ranking import gait_features, style_scores
from gaitopt.styles.rules import score


@pytest.fixture(scope="module")
def solver():
    return GaitSolver(synthesis.add_terms(GaitProblem("compass", "lgr", intervals=20)))


@pytest.fixture(scope="module")
def gaits(solver):
    """Effort gaits and style gaits: {(name, TL): gait}."""
    out = {}
    for step_length, labels in ((0.3, ("shuffle", "skim", "drag")), (0.6, ("lope",))):
        base = solver.solve(step_length, "effort")
        out["effort", step_length] = base
        for name in labels:
            out[name, step_length] = solver.solve(step_length, synthesis.recipe(name), guess=base)
    return out


@pytest.mark.parametrize(
    ("name", "step_length"), [("shuffle", 0.3), ("skim", 0.3), ("drag", 0.3), ("lope", 0.6)]
)
def test_a_style_solve_fits_its_label_better_than_the_effort_gait(gaits, solver, name, step_length):
    robot = solver.problem.robot
    styled, base = gaits[name, step_length], gaits["effort", step_length]
    assert styled.success and styled.verified, styled.verification.get("verified_reasons")
    assert base.verified
    mine = score(name, gait_features(styled, robot)).score
    theirs = score(name, gait_features(base, robot)).score
    assert mine > theirs + 0.1, (mine, theirs)
    assert style_scores(styled, robot)[name] == pytest.approx(mine)


@pytest.fixture(scope="module")
def fine_solver():
    """Slow styles (several swings, a long leisurely step) verify at 40 intervals."""
    return GaitSolver(synthesis.add_terms(GaitProblem("compass", "lgr", intervals=40)))


@pytest.mark.parametrize("name", ["stagger", "saunter"])
def test_slow_styles_are_made_too(fine_solver, name):
    robot = fine_solver.problem.robot
    base = fine_solver.solve(0.4, "effort")
    styled = fine_solver.solve(0.4, synthesis.recipe(name))
    assert styled.verified and base.verified, styled.verification.get("verified_reasons")
    mine = score(name, gait_features(styled, robot)).score
    assert mine > score(name, gait_features(base, robot)).score + 0.5


def test_effort_qualities_parse_and_bad_ones_are_named():
    assert synthesis.parse_effort("light, sustained=2,free") == {
        "laban-light": 1.0,
        "laban-sustained": 2.0,
        "laban-free": 1.0,
    }
    assert synthesis.style_cost("shuffle", "direct") == {
        **synthesis.RECIPES["shuffle"],
        "laban-direct": 1.0,
    }
    with pytest.raises(ValueError, match="unknown Effort quality 'heavy'; choose from light"):
        synthesis.parse_effort("heavy")
    with pytest.raises(ValueError, match="Effort weight: choose light or strong, not both"):
        synthesis.parse_effort("light,strong")
    with pytest.raises(ValueError, match="must be a number"):
        synthesis.parse_effort("light=much")
    with pytest.raises(ValueError, match="unknown style label 'amble'"):
        synthesis.recipe("amble")


@pytest.mark.parametrize(
    ("effort", "descriptor", "sign"),
    [
        ("light", "strength", -1),
        ("strong=0.2", "strength", 1),
        ("sustained", "suddenness", -1),
        ("free", "smoothness", 1),
        ("bound=0.2", "smoothness", -1),
        ("direct", "directness", 1),
        ("indirect=0.2", "directness", -1),
    ],
)
def test_each_effort_quality_moves_its_descriptor(solver, gaits, effort, descriptor, sign):
    """An Effort term does what its name says, against the effort gait at the same step."""
    robot = solver.problem.robot
    base = gaits["effort", 0.3]
    gait = solver.solve(0.3, synthesis.style_cost(effort=effort), guess=base)
    assert gait.success
    change = gait_features(gait, robot)[descriptor] - gait_features(base, robot)[descriptor]
    assert sign * change > 0, change


# --- the command line ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def library(tmp_path_factory, gaits, solver):
    path = tmp_path_factory.mktemp("styles") / "lib.sqlite"
    with Library(path, create=True) as lib:
        for gait in gaits.values():
            lib.add(gait, solver.problem.robot)
    return path


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_solve_with_a_style_reports_its_scores(capsys):
    code, out, _ = run(
        capsys, "solve", "--style", "shuffle", "--step-length", "0.3", "--intervals", "20", "--json"
    )
    s = json.loads(out)
    assert code == 0 and s["verified"]
    assert "style-lift" in s["cost_name"]
    assert set(s["styles"]) >= {"drag", "lope", "saunter", "shuffle", "skim", "stagger"}
    assert s["styles"]["shuffle"] == max(s["styles"].values())


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--style", "amble"], "unknown style label 'amble'"),
        (["--effort", "heavy"], "unknown Effort quality 'heavy'"),
    ],
)
def test_solve_rejects_unknown_styles(capsys, argv, message):
    code, out, err = run(capsys, "solve", *argv)
    assert code == 2 and message in err and "Traceback" not in err


def test_styles_command_ranks_per_label(capsys, library):
    code, out, _ = run(capsys, "styles", library, "--json")
    ranked = json.loads(out)
    assert code == 0
    assert set(ranked) == {"drag", "lope", "saunter", "shuffle", "skim", "stagger"}
    for rows in ranked.values():
        assert [set(r) for r in rows] == [{"id", "score", "reason", "step_length", "cost"}] * 6
        assert [r["score"] for r in rows] == sorted((r["score"] for r in rows), reverse=True)
    assert "style-lift" in ranked["shuffle"][0]["cost"]
    code, out, _ = run(capsys, "styles", library, "--label", "saunter")
    assert code == 0 and "no gait fits this label well" in out


def test_palette_command_writes_figure_and_gallery(capsys, library, tmp_path):
    code, out, _ = run(capsys, "palette", library, "-k", "3", "--out", tmp_path, "--json")
    p = json.loads(out)
    assert code == 0
    assert set(p) == {"gaits", "min_pairwise_distance", "figure", "gallery"}
    assert [set(g) for g in p["gaits"]] == [{"id", "label", "score", "step_length", "cost"}] * 3
    assert len({g["id"] for g in p["gaits"]}) == 3 and p["min_pairwise_distance"] > 0
    assert (tmp_path / "palette.png").stat().st_size > 10_000
    gallery = (tmp_path / "gallery" / "index.html").read_text()
    assert gallery.count("<iframe") == 3
    code, out, _ = run(capsys, "styles", library, "--map", tmp_path / "map.png")
    assert code == 0 and (tmp_path / "map.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["palette", "{lib}", "-k", "0", "--out", "{tmp}"], "1 <= k <= 6"),
        (["palette", "{lib}", "-k", "7", "--out", "{tmp}"], "1 <= k <= 6"),
        (["styles", "{lib}", "--label", "amble"], "unknown style label 'amble'"),
        (["styles", "{tmp}/none.sqlite"], "no gait library at"),
    ],
)
def test_bad_requests_are_one_line_errors(capsys, library, tmp_path, argv, message):
    argv = [a.format(lib=library, tmp=tmp_path) for a in argv]
    code, _, err = run(capsys, *argv)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_a_library_without_verified_gaits_says_so(capsys, tmp_path, gaits, solver):
    path = tmp_path / "unverified.sqlite"
    gait = gaits["effort", 0.3]
    unverified = type(gait)(**{**gait.__dict__, "verification": {**gait.verification}})
    unverified.verification["verified"] = False
    with Library(path, create=True) as lib:
        lib.add(unverified, solver.problem.robot)
    out_dir = tmp_path / "palette"
    for argv in (["styles", path], ["palette", path, "--out", out_dir]):
        code, _, err = run(capsys, *argv)
        assert code == 2
        assert f"no verified gaits in {path}: re-run the sweep" in err
    assert not out_dir.exists()  # no empty figure


def test_sweeps_take_effort_weights_as_a_grid_axis(tmp_path):
    from gaitopt.inputs import cost_choice
    from gaitopt.sweeps.grid import Grid
    from gaitopt.sweeps.pipeline import sweep

    mix = cost_choice("effort+laban-sustained*2")
    assert mix == {"effort": 1.0, "laban-sustained": 2.0}
    grid = Grid(cost=("effort", mix), step_length=(0.3, 0.32), intervals=20)
    report = sweep(grid, tmp_path / "lib.sqlite", executor="serial")
    assert report.n_success == 4
    assert report.n_success_by_cost == {"effort": 2, "effort*1+laban-sustained*2": 2}
    with Library(tmp_path / "lib.sqlite") as lib:
        styled = lib.query(cost="effort*1+laban-sustained*2", success=True)
    assert styled and all(e.spec.cost == mix for e in styled)
    assert all(math.isfinite(e.descriptors["suddenness"]) for e in styled)


def test_refining_a_style_gait_keeps_its_style_terms(solver):
    """Refinement re-solves on other mesh sizes of the same problem: the style terms go along."""
    coarse_problem = synthesis.add_terms(GaitProblem("compass", "lgr", intervals=10))
    finer = GaitSolver(coarse_problem).on_mesh(20)
    assert set(synthesis.TERMS) <= set(finer.problem.costs)
    cost = synthesis.recipe("shuffle")
    refined_mesh = finer.solve(0.3, cost, refine=False)
    direct = solver.solve(0.3, cost, refine=False)  # the module's 20-interval problem
    assert refined_mesh.spec.cost == cost
    assert refined_mesh.cost == pytest.approx(direct.cost, rel=1e-6)
