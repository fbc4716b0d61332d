"""Gaits made to a style, and the styles/palette commands on a small library of verified gaits.

One problem (compass, LGR 20 × 4, style terms registered) is built for the module; effort gaits at
20 intervals verify at these step lengths, and so do the recipes' gaits tested here (the slow
styles, stagger and saunter, at 40). A recipe's gait, solved cold as ``solve --style`` does, must
have its label as its own (best by the margin), not merely score higher than the effort gait.
"""

from __future__ import annotations

import json
import math

import pytest

from gaitopt.cli import main
from gaitopt.library.store import Library
from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving.solver import GaitSolver
from gaitopt.styles import rules, synthesis
from gaitopt.styles.ranking import features, gait_features, style_scores
from gaitopt.styles.rules import score


@pytest.fixture(scope="module")
def solver():
    return GaitSolver(synthesis.add_terms(GaitProblem("compass", "lgr", intervals=20)))


@pytest.fixture(scope="module")
def gaits(solver):
    """Effort gaits and style gaits (cold, as ``solve --style``): {(name, TL): gait}."""
    out = {}
    for step_length, labels in ((0.3, ("shuffle", "skim", "drag")), (0.6, ("lope",))):
        out["effort", step_length] = solver.solve(step_length, "effort")
        for name in labels:
            out[name, step_length] = solver.solve(step_length, synthesis.recipe(name))
    return out


@pytest.mark.parametrize(
    ("name", "step_length"), [("shuffle", 0.3), ("skim", 0.3), ("drag", 0.3), ("lope", 0.6)]
)
def test_a_style_solve_gets_its_label_and_the_effort_gait_does_not(
    gaits, solver, name, step_length
):
    robot = solver.problem.robot
    styled, base = gaits[name, step_length], gaits["effort", step_length]
    assert styled.success and styled.verified, styled.verification.get("verified_reasons")
    assert base.verified
    fit = rules.fit(gait_features(styled, robot))
    assert fit.label == name and fit.margin >= rules.MARGIN, fit.describe()
    assert style_scores(styled, robot)[name] == pytest.approx(fit.best.score)
    base_label = rules.fit(gait_features(base, robot)).label
    # A long stride is the step length's: the effort gait at TL 0.6 is a lope already.
    assert (base_label == name) is (name == "lope"), base_label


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
    fit = rules.fit(gait_features(styled, robot))
    assert fit.label == name and fit.margin >= rules.MARGIN, fit.describe()
    assert score(name, gait_features(base, robot)).score < 0.5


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


def test_solve_with_a_style_reports_its_label_score_and_margin(capsys):
    code, out, err = run(
        capsys, "solve", "--style", "shuffle", "--step-length", "0.2", "--intervals", "20", "--json"
    )
    s = json.loads(out)
    assert code == 0 and s["verified"] and not err
    assert "style-lift" in s["cost_name"]
    assert set(s["styles"]) >= {"drag", "lope", "saunter", "shuffle", "skim", "stagger"}
    others = max(v for k, v in s["styles"].items() if k != "shuffle")
    assert s["style"]["label"] == "shuffle" and s["style"]["met"] is True
    assert s["style"]["score"] == s["styles"]["shuffle"] >= 0.5
    assert s["style"]["margin"] == pytest.approx(s["styles"]["shuffle"] - others)
    assert s["style"]["margin"] >= 0.1 and s["style_fit"]["label"] == "shuffle"


def test_a_style_solve_that_misses_its_label_exits_1_saying_why(capsys):
    """Lope is a long stride: no cost makes a 0.3 m step one, and the solve says so."""
    code, out, err = run(
        capsys, "solve", "--style", "lope", "--step-length", "0.3", "--intervals", "20"
    )
    assert code == 1
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("gaitopt solve: --style lope missed: ")
    assert "long stride: no (step_ratio 0.3)" in err
    assert "--style MISSED" in out and "score 0.00" in out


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
    keys = {"id", "score", "margin", "own", "reason", "step_length", "cost"}
    for name, rows in ranked.items():
        assert [set(r) for r in rows] == [keys] * 6
        assert [r["score"] for r in rows] == sorted((r["score"] for r in rows), reverse=True)
        for r in rows:  # the margin is this label's score minus the gait's best other label's
            others = max(
                ranked[n][[x["id"] for x in ranked[n]].index(r["id"])]["score"]
                for n in ranked
                if n != name
            )
            assert r["margin"] == pytest.approx(r["score"] - others)
            assert (r["own"] == name) == (r["score"] >= 0.5 and r["margin"] >= 0.1)
    assert "style-lift" in ranked["shuffle"][0]["cost"]
    code, out, _ = run(capsys, "styles", library, "--label", "saunter")
    assert code == 0 and "no gait fits this label well" in out


GAIT_KEYS = {"id", "label", "score", "margin", "reason", "step_length", "cost"}


def test_palette_command_writes_figure_and_gallery(capsys, library, tmp_path):
    code, out, _ = run(capsys, "palette", library, "-k", "3", "--out", tmp_path, "--json")
    p = json.loads(out)
    assert code == 0
    assert set(p) == {"gaits", "missing", "min_pairwise_distance", "figure", "gallery"}
    assert [set(g) for g in p["gaits"]] == [GAIT_KEYS] * 3
    assert len({g["id"] for g in p["gaits"]}) == 3 and p["min_pairwise_distance"] > 0
    named = [g["label"] for g in p["gaits"] if g["label"]]
    assert len(set(named)) == len(named)  # unique names, or none
    assert (tmp_path / "palette.png").stat().st_size > 10_000
    gallery = (tmp_path / "gallery" / "index.html").read_text()
    assert gallery.count("<iframe") == 3
    code, out, _ = run(capsys, "styles", library, "--map", tmp_path / "map.png")
    assert code == 0 and (tmp_path / "map.png").stat().st_size > 10_000


def test_palette_labels_gives_each_label_its_own_verified_gait(capsys, library, tmp_path):
    """One distinct gait per label, each with that label as its own (by the margin); a label no
    gait has is listed as missing with why, never given a gait scoring 0."""
    labels = ["drag", "lope", "saunter", "shuffle", "skim", "stagger"]
    code, out, _ = run(capsys, "palette", library, "--labels", ",".join(labels), "--json")
    p = json.loads(out)
    assert code == 0 and p["figure"] is None  # no --out: no figure
    with Library(library) as lib:
        fits = {e.id: rules.fit(features(e)) for e in lib.query(verified=True)}
    for g in p["gaits"]:
        fit = fits[g["id"]]
        assert set(g) == GAIT_KEYS and fit.label == g["label"]
        assert g["score"] == pytest.approx(fit.best.score) and g["margin"] >= 0.1
    given = [g["label"] for g in p["gaits"]]
    assert len({g["id"] for g in p["gaits"]}) == len(given) == len(set(given))
    missing = [m["label"] for m in p["missing"]]
    assert sorted(given + missing) == sorted(labels)
    for name in missing:  # truly no verified gait has it as its own label
        assert all(f.label != name for f in fits.values())
    # what palette --json prints, study create --palette reads (issue 24: it exited 2)
    (tmp_path / "palette.json").write_text(out)
    from gaitopt.study.create import read_palette

    assert [(g.id, g.label) for g in read_palette(tmp_path / "palette.json", warn=print)] == [
        (g["id"], g["label"]) for g in p["gaits"]
    ]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["palette", "{lib}", "-k", "0", "--out", "{tmp}"], "1 <= k <= 6"),
        (["palette", "{lib}", "-k", "7", "--out", "{tmp}"], "1 <= k <= 6"),
        (["palette", "{lib}", "--labels", "drag,amble"], "unknown style label 'amble'"),
        (["palette", "{lib}", "--labels", "drag,lope,drag"], "label 'drag' given twice"),
        (["palette", "{lib}", "--labels", "drag", "-k", "2"], "give -k K"),
        (["styles", "{lib}", "--label", "amble"], "unknown style label 'amble'"),
        (["styles", "{tmp}/none.sqlite"], "no gait library at"),
    ],
)
def test_bad_requests_are_one_line_errors(capsys, library, tmp_path, argv, message):
    argv = [a.format(lib=library, tmp=tmp_path) for a in argv]
    code, _, err = run(capsys, *argv)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_more_labels_than_verified_gaits_is_refused(capsys, tmp_path, gaits, solver):
    path = tmp_path / "two.sqlite"
    with Library(path, create=True) as lib:
        for key in (("effort", 0.3), ("lope", 0.6)):
            lib.add(gaits[key], solver.problem.robot)
    code, out, err = run(capsys, "palette", path, "--labels", "drag,lope,skim", "--out", tmp_path)
    assert code == 2 and not out and len(err.strip().splitlines()) == 1
    assert "--labels asks for 3 labels but" in err and "has only 2 verified gaits" in err
    assert not (tmp_path / "palette.png").exists()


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


def test_the_swing_leg_acceleration_term_is_the_time_derivative_on_a_free_flyer():
    """The Laban 'sustained' term squares the swing leg's angular acceleration; on a quaternion
    base (nq = 13, nv = 12) it is the derivative of the angle rate along Pinocchio's own motion
    q(t) = integrate(q0, t v) at constant v (so a = 0), taken by central differences."""
    import casadi as ca
    import numpy as np
    import pinocchio as pin

    import gaitopt
    from gaitopt.model.kinematics import Kinematics
    from gaitopt.problem.costs import Point
    from gaitopt.styles.descriptors import scales

    robot = gaitopt.load_robot("core_biped")
    kin = Kinematics(robot)
    q, v, a = (ca.SX.sym(n, k) for n, k in (("q", robot.nq), ("v", robot.nv), ("a", robot.nv)))
    u, lam = ca.SX.sym("u", len(robot.description.actuated)), ca.SX.sym("lam", 3)
    point = Point(ca.SX.sym("t"), q, v, a, u, lam, kin)
    term = ca.Function("sustained", [q, v, a], [synthesis._terms(robot)["laban-sustained"](point)])
    rate = ca.Function("rate", [q, v], [kin.swing_leg(q, v)[1]])
    q_dot = ca.Function("q_dot", [q, v], [kin.configuration_rate(q, v)])
    s = scales(robot)
    rng = np.random.default_rng(5)
    for _ in range(5):
        q0 = pin.integrate(robot.model, pin.neutral(robot.model), rng.uniform(-0.3, 0.3, robot.nv))
        v0 = rng.uniform(-1.0, 1.0, robot.nv)
        h = 1e-5
        ahead, behind = (pin.integrate(robot.model, q0, t * v0) for t in (h, -h))
        np.testing.assert_allclose(
            np.array(q_dot(q0, v0)).ravel(), (ahead - behind) / (2 * h), atol=1e-8
        )
        derivative = float(rate(ahead, v0) - rate(behind, v0)) / (2 * h)
        expected = synthesis.GAINS["laban-sustained"] * (derivative * s["leg_length"] / s["g"]) ** 2
        got = float(term(q0, v0, np.zeros(robot.nv)))
        assert got == pytest.approx(expected, rel=1e-5, abs=1e-9)
