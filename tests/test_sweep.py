"""Sweeps into gait libraries: continuation, distinct optima, resuming after kill -9, Dask."""

import contextlib
import io
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest

from gaitopt import inputs
from gaitopt.library.store import Library
from gaitopt.results.verify import DEFAULT_TOLERANCE
from gaitopt.sweeps.grid import STUDY_COSTS, STUDY_STEP_LENGTHS, Grid
from gaitopt.sweeps.pipeline import sweep
from gaitopt.sweeps.taskgraph import TaskGraph

SMALL = Grid(step_length=(0.3, 0.4, 0.5), cost=("effort", "constant"))


@pytest.fixture(scope="module")
def small_library(tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep") / "small.sqlite"
    report = sweep(SMALL, path, executor="serial")
    return path, report


def test_default_grid_is_the_studys():
    grid = Grid()
    assert len(STUDY_STEP_LENGTHS) == 81 and STUDY_STEP_LENGTHS[0] == 0.1
    assert STUDY_STEP_LENGTHS[-1] == 0.9 and set(grid.cost) == set(STUDY_COSTS)
    assert len(grid) == 324


def test_small_sweep_solves_every_point(small_library):
    path, report = small_library
    assert report.n_total == 6
    assert report.n_success == 6
    assert report.n_success_by_cost == {"effort": 3, "constant": 3}
    lib = Library(path)
    assert report.n_gaits == len(lib) >= 6


def test_distinct_optima_are_kept_lowest_first(small_library):
    lib = Library(small_library[0])
    for step in SMALL.step_length:
        branches = lib.query(cost="effort", step_length=step, order_by="branch")
        costs = [b.summary["cost"] for b in branches]
        assert costs == sorted(costs)
        times = [b.summary["step_time"] for b in branches]
        for i in range(len(branches)):
            for j in range(i):
                assert abs(times[i] - times[j]) > 1e-3 or abs(costs[i] - costs[j]) > 1e-4
    # the study's effort problem has a fast branch at TL = 0.5 (t_f ≈ 0.6 s, ∫u² ≈ 10.2)
    fast = [b for b in lib.query(cost="effort", step_length=0.5) if b.summary["step_time"] < 1]
    assert fast and fast[0].summary["cost"] == pytest.approx(10.2, rel=0.03)


def test_every_stored_gait_is_verified(small_library):
    for entry in Library(small_library[0]).query(success=True):
        assert entry.summary["max_state_error"] is not None
        assert entry.summary["periodicity_error"] is not None


def test_a_finished_sweep_resumes_to_nothing(small_library):
    path, _ = small_library
    before = len(Library(path))
    report = sweep(SMALL, path, executor="serial")
    assert report.n_skipped == 6
    assert len(Library(path)) == before


def test_robot_parameters_are_a_grid_axis(tmp_path):
    grid = Grid(step_length=(0.4,), cost=("effort",), robot_parameters={"leg_length": (1.0, 1.2)})
    sweep(grid, tmp_path / "legs.sqlite", executor="serial", starts=[(0.64, False)])
    legs = {
        e.spec.robot_parameters["leg_length"] for e in Library(tmp_path / "legs.sqlite").query()
    }
    assert legs == {1.0, 1.2}


def _count(path):
    try:
        with sqlite3.connect(path, timeout=30) as db:
            return db.execute("SELECT COUNT(*) FROM gaits").fetchone()[0]
    except sqlite3.Error:
        return 0


@pytest.mark.slow
def test_kill_minus_nine_and_resume(tmp_path):
    path = tmp_path / "killed.sqlite"
    cmd = [
        sys.executable,
        "-m",
        "gaitopt.cli",
        "sweep",
        "--step-length",
        "0.3:0.6:0.1",
        "--cost",
        "effort,constant",
        "--library",
        str(path),
        "--executor",
        "serial",
        "--json",
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True, cwd=tmp_path
    )
    deadline = time.monotonic() + 900  # a hang guard: the loop ends when the gaits are stored
    while _count(path) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = _count(path)
    assert kept >= 2
    with sqlite3.connect(path) as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    done = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=tmp_path)
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["n_total"] == 8
    with sqlite3.connect(path) as db:
        rows = db.execute("SELECT point, branch, COUNT(*) FROM gaits GROUP BY point, branch")
        assert all(n == 1 for _, _, n in rows)
        points = db.execute("SELECT COUNT(DISTINCT point) FROM gaits").fetchone()[0]
    assert points == 8
    assert _count(path) >= kept


@pytest.mark.slow
def test_dask_executor_on_a_local_cluster(tmp_path):
    pytest.importorskip("distributed")
    grid = Grid(step_length=(0.4, 0.5), cost=("effort",))
    report = sweep(grid, tmp_path / "dask.sqlite", executor="dask", workers=2)
    assert report.n_success == 2
    serial = sweep(grid, tmp_path / "serial.sqlite", executor="serial")
    a = {round(e.summary["cost"], 6) for e in Library(tmp_path / "dask.sqlite").query()}
    b = {round(e.summary["cost"], 6) for e in Library(tmp_path / "serial.sqlite").query()}
    assert a == b and serial.n_success == 2


def test_sweeps_refine_every_gait_to_the_tolerance_by_default(tmp_path):
    path = tmp_path / "refined.sqlite"
    grid = Grid(step_length=(0.5,), cost=("effort",))
    report = sweep(grid, path, executor="serial", starts=[(0.64, False)])
    assert report.n_verified == 1 and report.n_verified_gaits == report.n_gaits == 1
    (entry,) = Library(path).query()
    assert entry.summary["verified"] is True and entry.summary["tolerance"] == 1e-3
    assert entry.summary["max_state_error"] <= 1e-3
    assert entry.spec.intervals > 10  # the default mesh (10) misses 1e-3 for this gait
    assert entry.gait().verification["first_mesh_error"] > 1e-3  # which the gait records
    again = sweep(grid, path, executor="serial", starts=[(0.64, False)])
    assert again.n_skipped == 1 and len(Library(path)) == 1
    coarse = sweep(grid, tmp_path / "coarse.sqlite", executor="serial", refine=False)
    (entry,) = Library(tmp_path / "coarse.sqlite").query()
    assert coarse.n_success == 1 and coarse.n_verified == 0
    assert entry.summary["verified"] is False and entry.spec.intervals == 10
    assert any("state error" in r for r in entry.summary["verified_reasons"])


def test_bounds_are_grid_axes(tmp_path):
    """Velocity limits and position bounds sweep like any other parameter, and bind."""
    grid = Grid(
        step_length=(0.4,),
        cost=("effort",),
        velocity_limit=(None, 2.0),
        position_bounds=(None, {"hip_b": (-0.25, 0.25)}),
    )
    report = sweep(grid, tmp_path / "bounds.sqlite", executor="serial", starts=[(0.64, False)])
    assert report.n_total == 4
    for entry in Library(tmp_path / "bounds.sqlite").query(success=True):
        g = entry.gait()
        if entry.spec.velocity_limit:
            assert abs(g.v[:, g.coordinate_names.index("hip_b")]).max() <= 2.0 + 1e-7
        if entry.spec.position_bounds:
            assert abs(g.coordinate("hip_b")).max() <= 0.25 + 1e-7


def test_a_bad_grid_fails_before_anything_is_written(tmp_path):
    from gaitopt.solving.solver import GaitError

    path = tmp_path / "never.sqlite"
    with pytest.raises(GaitError, match="unknown cost"):
        sweep(Grid(step_length=(0.3,), cost=("fast",)), path, executor="serial")
    with pytest.raises(GaitError, match="reach"):
        sweep(Grid(step_length=(0.3, 2.5), cost=("effort",)), path, executor="serial")
    assert not path.exists()


def test_segments_start_at_the_seeds_resolution_and_chain_down_and_up(tmp_path, monkeypatch):
    """A line cut into two segments: its first point (the seed) is refined from the default
    mesh; the second segment's anchor starts on as many intervals as the seed's refined mesh,
    spread evenly, not on 10 intervals; the points beside each anchor continue from it on its
    refined mesh."""
    import gaitopt.sweeps.tasks as tasks

    starts = []
    real_start_on = tasks.start_on

    def start_on(solver, coarse, model, *args):
        real_solve = type(solver).solve_spec

        def solve_spec(self, spec, **kwargs):  # the anchor's first solve, on which mesh
            starts.append((model.spec.intervals, kwargs["mesh"]))
            return real_solve(self, spec, **kwargs)

        monkeypatch.setattr(type(solver), "solve_spec", solve_spec)
        try:
            return real_start_on(solver, coarse, model, *args)
        finally:
            monkeypatch.setattr(type(solver), "solve_spec", real_solve)

    monkeypatch.setattr(tasks, "start_on", start_on)
    path = tmp_path / "chained.sqlite"
    grid = Grid(step_length=(0.47, 0.48, 0.49, 0.5, 0.51), cost=("effort",))
    report = sweep(
        grid, path, executor="serial", starts=[(0.64, False)], parallelism=2, schedule="segments"
    )
    (seed_intervals, mesh), *_ = starts
    assert len(mesh) == seed_intervals > 10 and np.allclose(mesh, 1.0 / seed_intervals)
    assert report.n_verified == 5
    with Library(path) as lib:
        gaits = {e.spec.step_length: e.gait() for e in lib.query(branch=0)}
    first = {s: g.verification["refinement"]["meshes"][0] for s, g in gaits.items()}
    assert first[0.47]["intervals"] == 10  # the seed: refined from the default mesh
    seed = gaits[0.47]
    assert seed.spec.intervals > 10
    assert first[0.5]["intervals"] == seed.spec.intervals  # the anchor, at its resolution
    assert first[0.48]["intervals"] == seed.spec.intervals  # up from the seed
    assert first[0.49]["intervals"] == gaits[0.5].spec.intervals  # down from the anchor
    assert first[0.51]["intervals"] == gaits[0.5].spec.intervals  # up from the anchor
    graph = TaskGraph.read(report.tasks_file)
    kinds = {t.label: t for t in graph.tasks}
    seed_task = kinds["seed effort TL 0.47"]
    anchor = kinds["anchor effort TL 0.5"]
    assert seed_task.id in anchor.deps  # it waited for the seed's mesh
    for chain in ("down effort TL 0.49", "up effort TL 0.51"):
        assert anchor.id in kinds[chain].deps and seed_task.id not in kinds[chain].deps
    assert report.work_seconds == pytest.approx(sum(t.seconds for t in graph.tasks))
    assert report.critical_path_seconds == pytest.approx(graph.critical_path_seconds)
    assert report.critical_path_seconds < report.work_seconds


def test_finished_points_are_kept_when_a_later_segment_fails(tmp_path, monkeypatch):
    """A line is stored once it is reconciled; if one of its tasks fails, the points finished
    so far are stored all the same."""
    import gaitopt.sweeps.schedule as sc

    real = sc.finish_segment

    def failing(line, candidates, *args):
        if min(candidates) > 0.485:  # the second segment's anchor and chains
            raise RuntimeError("worker died")
        return real(line, candidates, *args)

    monkeypatch.setattr(sc, "finish_segment", failing)
    path = tmp_path / "kept.sqlite"
    grid = Grid(step_length=(0.47, 0.48, 0.49, 0.5, 0.51), cost=("effort",))
    with pytest.raises(RuntimeError, match="worker died"):
        sweep(
            grid,
            path,
            executor="serial",
            starts=[(0.64, False)],
            parallelism=2,
            schedule="segments",
        )
    with Library(path) as lib:
        assert sorted({e.spec.step_length for e in lib.query()}) == [0.47, 0.48]
        assert all(e.summary["verified"] for e in lib.query())


def test_a_lower_branch_found_late_is_followed_back():
    """At TL 0.51 the refined slow effort gait is the lower branch; TL 0.50 holds only the fast
    one. Following the slow gait back finds TL 0.50's slow optimum, whose cost and step time an
    independent implementation converged to (0.86539, T 2.6441 s, N = 320 Hermite-Simpson) —
    within a segment, and from a segment's first point into the segment before it."""
    from gaitopt.sweeps.branches import add_branch, extend_back, follow_back, keep_branches
    from gaitopt.sweeps.tasks import solver_for as _solver

    (line,) = Grid(step_length=(0.5, 0.51), cost=("effort",)).lines()
    solver = _solver(line)
    fast = solver.solve(0.5, "effort", step_time_guess=0.64, engine="casadi")
    slow = solver.solve(0.51, "effort", step_time_guess=2.9, engine="casadi")
    assert fast.verified and slow.verified and slow.cost < fast.cost and fast.step_time < 1.5
    refined = {0.5: [fast], 0.51: [slow]}
    assert extend_back(line, refined, DEFAULT_TOLERANCE) == {}
    found, kept = refined[0.5]
    assert kept is fast and found.verified
    assert found.cost == pytest.approx(0.86539, rel=2e-3)
    assert found.step_time == pytest.approx(2.6441, rel=2e-3)
    assert found.verification["continued_back_from"] == 0.51
    again = {0.5: [found, fast], 0.51: [slow]}  # nothing lower to follow: no solve, no change
    extend_back(line, again, DEFAULT_TOLERANCE)
    assert again[0.5] == [found, fast]
    # TL 0.50 in the segment before: only its lowest cost is known; the gait found is returned,
    # stripped of its solver state, by the sweep's job that follows a finished segment back
    behind = follow_back(line, {0.51: slow}, DEFAULT_TOLERANCE, behind={0.5: fast.cost})
    assert behind[0.5].cost == pytest.approx(found.cost, rel=1e-4) and behind[0.5].warm is None
    # within the segment: the lower gait of its own point is returned too
    own = follow_back(line, {0.5: fast, 0.51: slow}, DEFAULT_TOLERANCE)
    assert list(own) == [0.5] and own[0.5].cost == pytest.approx(found.cost, rel=1e-4)
    stored = keep_branches([fast])
    merged = add_branch(stored, behind[0.5])
    assert merged[0] is behind[0.5] and merged[1] is fast  # the lower one first
    assert [g.verification.get("dropped_branches") for g in merged] == [0, None]
    assert follow_back(line, {0.51: slow}, DEFAULT_TOLERANCE, behind={0.5: found.cost}) == {}


def test_a_sharp_fall_of_the_cost_marks_a_new_branch():
    from gaitopt.sweeps.branches import _dropped

    assert _dropped(back=1.0, here=0.5, earlier=None)
    assert not _dropped(back=1.0, here=0.9, earlier=1.1)  # the same fall as the step before
    assert _dropped(back=1.0, here=0.7, earlier=1.1)  # three times it
    assert _dropped(back=1.0, here=0.9, earlier=0.8)  # a rise, then a fall
    assert not _dropped(back=1.0, here=1.2, earlier=None)  # a rise is never a new lower branch
    assert not _dropped(back=0.0135, here=0.01349, earlier=None)  # 0.07 %: the same optimum
    assert _dropped(back=0.0135, here=0.0130, earlier=None)  # a small cost falls relatively


def test_both_schedules_give_the_same_coarse_points_and_say_which_ran(tmp_path):
    """``--schedule`` reaches the sweep and its report (coarse: a few points in seconds); a bad
    value is refused before a file is touched (see tests/test_hardening.py for the message), and
    ``sweep(schedule=...)`` refuses it the same way."""
    from gaitopt.cli import main

    def run(schedule: str) -> tuple[dict, dict]:
        path = tmp_path / f"{schedule}.sqlite"
        argv = ["sweep", "--executor", "serial", "--no-refine", "--step-length", "0.3,0.35,0.4",
                "--cost", "effort", "--library", str(path), "--json", "--schedule", schedule]  # fmt: skip
        with contextlib.redirect_stdout(io.StringIO()) as out:
            assert main(argv) == 0
        with Library(path) as lib:
            costs = {(e.spec.step_length, e.branch): e.cost for e in lib.query()}
        return json.loads(out.getvalue().strip().splitlines()[-1]), costs

    (serial, a), (segmented, b) = run("serial"), run("segments")
    assert serial["schedule"] == "serial" and segmented["schedule"] == "segments"
    assert a.keys() == b.keys() and len({s for s, _ in a}) == 3
    assert a == pytest.approx(b, rel=1e-6)
    assert serial["workers"] == 1 and serial["work_seconds"] >= serial["critical_path_seconds"] > 0
    with pytest.raises(inputs.InputError, match="unknown schedule 'parallel'"):
        sweep(SMALL, tmp_path / "bad.sqlite", executor="serial", schedule="parallel")
    assert not (tmp_path / "bad.sqlite").exists()


def test_cut_for_pins_how_a_segments_sweep_cuts_its_lines(tmp_path, capsys):
    """``--cut-for N`` cuts lines for N workers whatever the sweep runs on: a 9-point line run
    in-process (one worker) is cut for 4 into 3 segments (two anchors), where without it it is
    cut for its one worker into 2 (one anchor). Without --schedule segments, or below 1, it is
    refused in one line before a file is written."""
    from gaitopt.cli import main

    def anchors(name: str, *extra: str) -> int:
        path = tmp_path / f"{name}.sqlite"
        argv = ["sweep", "--executor", "serial", "--step-length", "0.40:0.48:0.01", "--cost",
                "effort", "--library", str(path), "--json", "--schedule", "segments", *extra]  # fmt: skip
        assert main(argv) == 0
        report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        assert report["n_verified"] == 9
        return [t.kind for t in TaskGraph.read(report["tasks_file"]).tasks].count("anchor")

    assert anchors("own") == 1
    assert anchors("four", "--cut-for", "4") == 2
    for extra in (["--cut-for", "4"], ["--schedule", "segments", "--cut-for", "0"]):
        path = tmp_path / "refused.sqlite"
        argv = ["sweep", "--step-length", "0.4", "--cost", "effort", "--library", str(path),
                *extra]  # fmt: skip
        try:
            status = main(argv)
        except SystemExit as exc:  # argparse's refusal of a bad number
            status = exc.code
        assert status == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--cut-for" in err[0] and not path.exists()
