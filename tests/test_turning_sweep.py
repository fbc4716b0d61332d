"""Turning as a sweep axis and in libraries: a Bolt sweep over step length × turning stores each
stride's two steps, linked, verified, with the heading change the turn asks for; the straight line
of the same grid stores ordinary gaits; older libraries and gait files still open; a robot that
cannot turn, or a turn that is not a number, is refused before anything is solved or written.

One tiny grid (two step lengths × {straight, ψ}) is solved once for the module: its strides are
the expensive part (see the README's turning section for the figures)."""

from __future__ import annotations

import json
import math
import sqlite3
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from library_fixtures import compass_gait

from gaitopt.inputs import InputError
from gaitopt.library.store import Library, LibraryError, point_key, stride_partner_point
from gaitopt.results.gait import Gait
from gaitopt.results.metrics import gait_metrics, lateral_sway
from gaitopt.results.verify import DEFAULT_TOLERANCE, ContactModel
from gaitopt.solving.solver import GaitError
from gaitopt.solving.stride import link_error
from gaitopt.sweeps.grid import Grid
from gaitopt.sweeps.pipeline import sweep
from gaitopt.sweeps.report import summary_table

STEPS, WIDTH, PSI = (0.15, 0.16), 0.2, 0.15
GRID = Grid(
    robot="bolt", step_length=STEPS, cost=("effort",), step_width=(WIDTH,), turning=(0, PSI)
)
P = np.diag([1.0, -1.0, 1.0])  # the reflection y -> -y


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    path = tmp_path_factory.mktemp("turning") / "turning.sqlite"
    report = sweep(GRID, path, executor="local", workers=2)  # the two lines side by side
    return path, report


@pytest.fixture(scope="module")
def lib(swept):
    with Library(swept[0]) as library:
        yield library


def _yaw_over_stride(a: Gait, b: Gait) -> float:
    """Step B's final base yaw in step A's frame (un-mirrored, then moved by B's frame: A's
    landing point turned by ψ) minus A's initial yaw, by plain SE(3) products."""
    mirrored = pin.XYZQUATToSE3(b.q[-1][:7])
    unmirrored = pin.SE3(P @ mirrored.rotation @ P, P @ mirrored.translation)
    frame_b = pin.SE3(pin.rpy.rpyToMatrix(0, 0, PSI), np.array([a.step_length, -WIDTH, 0.0]))
    end, start = (frame_b * unmirrored).rotation, pin.XYZQUATToSE3(a.q[0][:7]).rotation
    return math.atan2(end[1, 0], end[0, 0]) - math.atan2(start[1, 0], start[0, 0])


def _gaits_counted(path) -> int:
    """Stored gaits with a stride counted once (a straight point may hold several branches)."""
    with Library(path) as library:
        return len(library.query(turning=0.0)) + len(library.query(turning=PSI)) // 2


@pytest.mark.slow
def test_a_stride_point_counts_once_and_every_point_verifies(swept):
    path, report = swept
    assert report.n_total == 4  # two step lengths × (straight, turning)
    assert report.n_verified == report.n_success == 4
    assert report.n_verified_by_cost == {"effort": 4}
    with Library(path) as library:
        assert len(library.query(turning=PSI)) == 4  # two strides, two steps each
    assert report.n_gaits == report.n_verified_gaits == _gaits_counted(path)


@pytest.mark.slow
def test_turning_queries_find_both_steps_of_each_stride(lib):
    steps = lib.query(turning=PSI)
    assert len(steps) == 4 and sorted(e.summary["stride"]["step"] for e in steps) == list("AABB")
    strides = lib.query(turning=PSI, stride_step="A", order_by="step_length")
    assert [e.spec.step_length for e in strides] == list(STEPS)
    for e in steps:
        assert e.spec.turning == PSI and e.spec.step_width == WIDTH


@pytest.mark.slow
def test_stored_strides_turn_by_twice_the_turn_and_verify(lib, bolt):
    contact = ContactModel(bolt)
    for entry in lib.query(turning=PSI, stride_step="A"):
        stride = entry.stride()
        a, b = stride.steps
        assert stride.turning == PSI
        assert stride.heading_change == pytest.approx(2 * PSI, abs=1e-8)
        assert _yaw_over_stride(a, b) == pytest.approx(2 * PSI, abs=1e-8)
        assert stride.verified is True and a.verified is True and b.verified is True
        # the links re-simulated from the stored trajectories (numeric Pinocchio, DOP853)
        for step, other, heading in ((a, b, PSI), (b, a, -PSI)):
            assert link_error(bolt, contact, step, other, heading) < DEFAULT_TOLERANCE.periodicity
        assert np.abs(a.q - b.q).max() > 1e-2  # two different steps, not one mirrored


@pytest.mark.slow
def test_partner_links_are_consistent(lib):
    for entry in lib.query(turning=PSI):
        link = entry.summary["stride"]
        partner = lib.query(point=link["partner"]["point"], branch=link["partner"]["branch"])
        assert len(partner) == 1
        back = partner[0].summary["stride"]
        assert back["partner"] == {"point": entry.point, "branch": entry.branch}
        assert {back["step"], link["step"]} == {"A", "B"}
        if link["step"] == "A":  # A is filed at the point the sweep asked for, B beside it
            asked = json.loads(entry.point)
            assert asked["turning"] == PSI and asked["step_length"] == entry.spec.step_length
            assert partner[0].point == stride_partner_point(entry.point)
            # storing the stride again changes nothing: the same two rows
            assert lib.add_stride(entry.stride(), point=entry.point) == (entry.id, partner[0].id)
        # either step gives the same stride back
        a, b = entry.stride().steps
        a2, b2 = partner[0].stride().steps
        np.testing.assert_array_equal(a.q, a2.q)
        np.testing.assert_array_equal(b.q, b2.q)


@pytest.mark.slow
def test_metrics_apply_per_step(lib, bolt):
    for entry in lib.query(turning=PSI):
        gait = entry.gait()
        expected = gait_metrics(gait, bolt)
        for name, value in expected.items():
            assert entry.metrics[name] == pytest.approx(value, rel=1e-12, abs=1e-12)
        assert 0.0 < lateral_sway(gait, bolt) < 0.2  # a 3D step sways over its stance foot


@pytest.mark.slow
def test_neighbouring_strides_start_warm(lib):
    first, second = lib.query(turning=PSI, stride_step="A", order_by="step_length")
    cold, warm = first.summary["stride"]["solves"], second.summary["stride"]["solves"]
    assert cold["start"] == "step" and cold["straight_iterations"] > 0
    assert warm["start"] == "stride" and warm["straight_iterations"] == 0


@pytest.mark.slow
def test_the_straight_line_stores_ordinary_gaits(lib):
    straight = lib.query(turning=0.0)
    assert {e.spec.step_length for e in straight} == set(STEPS)  # each point, with its branches
    assert all(e.summary.get("verified") for e in straight)
    for e in straight:
        assert e.spec.turning == 0.0 and "stride" not in e.summary
        assert "turning" not in json.loads(e.point)  # keys as before turning existed
        with pytest.raises(LibraryError, match="not a step of a stride"):
            e.stride()


@pytest.mark.slow
def test_resuming_and_the_cli_report_count_strides_once(swept, capsys):
    from gaitopt.cli import main

    path, _ = swept
    argv = ["sweep", "--robot", "bolt", "--step-length", "0.15,0.16", "--cost", "effort"]
    argv += ["--step-width", "0.2", "--turning", f"0,{PSI}", "--library", str(path)]
    assert main([*argv, "--executor", "serial", "--json"]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["n_skipped"] == 4 and report["n_total"] == 4
    gaits = _gaits_counted(path)
    assert report["n_verified"] == 4 and report["n_gaits"] == gaits
    table = summary_table(path).splitlines()
    assert table[1].split()[:5] == ["effort", "4", "4", str(gaits), str(gaits)]


# --- older files ---------------------------------------------------------------------------
def test_a_library_from_before_turning_opens_and_queries(tmp_path):
    path = tmp_path / "old.sqlite"
    gait = compass_gait()
    with Library(path, create=True) as lib:
        lib.add(gait)
    conn = sqlite3.connect(path)  # the schema before turning: no turning or stride columns
    conn.execute("ALTER TABLE gaits DROP COLUMN turning")
    conn.execute("ALTER TABLE gaits DROP COLUMN stride_step")
    conn.commit()
    conn.close()
    with Library(path) as lib:
        (entry,) = lib.query(turning=0.0)
        assert entry.point == point_key(gait.spec) and "turning" not in json.loads(entry.point)
        assert lib.query(turning=PSI) == [] and lib.query(stride_step=None)[0].id == entry.id
        np.testing.assert_array_equal(entry.gait().q, gait.q)
        assert lib.has(gait.spec)


def test_step_width_is_a_column_and_a_library_from_before_it_reads_it_from_the_spec(tmp_path):
    path = tmp_path / "widths.sqlite"
    gait = compass_gait()
    wide = replace(gait, spec=replace(gait.spec, step_width=WIDTH))
    with Library(path, create=True) as lib:
        lib.add(gait)
        lib.add(wide)
        assert [e.spec.step_width for e in lib.query(step_width=WIDTH)] == [WIDTH]
        assert list(lib.to_dataframe()["step_width"]) == [0.0, WIDTH]
    conn = sqlite3.connect(path)  # the schema before the column
    conn.execute("ALTER TABLE gaits DROP COLUMN step_width")
    conn.commit()
    conn.close()
    with Library(path) as lib:
        (entry,) = lib.query(step_width=WIDTH)
        assert entry.spec.step_width == WIDTH and len(lib.query(step_width=0.0)) == 1


def test_gait_files_keep_step_width_and_turning(tmp_path):
    gait = compass_gait()
    turned = replace(gait, spec=replace(gait.spec, step_width=WIDTH, turning=PSI))
    back = Gait.load(turned.save(tmp_path / "turned.npz"))
    assert back.spec == turned.spec
    plain = json.loads(str(np.load(gait.save(tmp_path / "plain.npz"))["meta"]))
    assert "turning" not in plain["spec"] and "step_width" not in plain["spec"]


# --- bad input -----------------------------------------------------------------------------
def test_a_robot_that_cannot_turn_is_refused_before_anything(tmp_path):
    path = tmp_path / "never.sqlite"
    with pytest.raises(GaitError, match="'compass' has no free-flyer base"):
        sweep(Grid(step_length=(0.3,), cost=("effort",), turning=(0.1,)), path, executor="serial")
    with pytest.raises(InputError, match="turning must be a finite number"):
        sweep(Grid(robot="bolt", step_length=(0.15,), turning=(math.nan,)), path)
    assert not path.exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--turning", "0.1"], "'compass' has no free-flyer base"),
        (["--robot", "bolt", "--step-width", "0.2", "--turning", "nan"], "finite number"),
    ],
)
def test_the_cli_refuses_bad_turning_in_one_line(argv, message, capsys, tmp_path, monkeypatch):
    from gaitopt.cli import main

    monkeypatch.chdir(tmp_path)
    status = main(["sweep", "--step-length", "0.3", "--cost", "effort", *argv])
    assert status == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())
