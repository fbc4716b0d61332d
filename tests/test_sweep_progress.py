"""A sweep's progress (gaitopt.sweeps.progress): the bar advances with every solve while refinement
runs, in this process and from worker processes, and ``--verbose`` says how each point ended."""

from __future__ import annotations

import re

import pytest

from gaitopt.cli import main
from gaitopt.library.store import Library
from gaitopt.solving.solver import GaitSolver
from gaitopt.sweeps.grid import Grid
from gaitopt.sweeps.pipeline import sweep
from gaitopt.sweeps.progress import SweepProgress

#: One point that the default mesh does not verify (it refines once, to 12 intervals).
GRID = Grid(step_length=(0.5,), cost=("effort",))
STARTS = [(0.64, False)]


def _final_bar(err: str) -> str:
    """The bar's last state in what tqdm wrote (it redraws the line with carriage returns)."""
    return [line for line in re.split(r"[\r\n]", err) if line.startswith("sweep:")][-1]


def test_the_bar_advances_with_every_solve_before_any_point_is_stored(
    tmp_path, monkeypatch, capsys
):
    solves = []
    solve_spec = GaitSolver.solve_spec

    def counted(self, *args, **kwargs):
        solves.append(args[0].step_length)
        return solve_spec(self, *args, **kwargs)

    seen = []
    hear = SweepProgress.hear

    def watched(self, values):
        hear(self, values)
        seen.append((self.solves, self.done, self.last))

    monkeypatch.setattr(GaitSolver, "solve_spec", counted)
    monkeypatch.setattr(SweepProgress, "hear", watched)
    path = tmp_path / "progress.sqlite"
    report = sweep(GRID, path, executor="serial", starts=STARTS, progress=True, verbose=True)
    assert report.n_verified == 1
    (entry,) = Library(path).query()
    record = entry.gait().verification["refinement"]
    assert record["rounds"] >= 1  # a point with refinement to show
    # one step of the bar per IPOPT solve of the sweep, each while the point was not yet stored
    assert [count for count, _, _ in seen] == list(range(1, len(solves) + 1))
    assert {done for _, done, _ in seen} == {0}
    last = seen[-1][2]
    assert (last.round, last.intervals, last.degree) == (
        record["rounds"],
        entry.spec.intervals,
        entry.spec.degree,
    )
    err = capsys.readouterr().err
    bar = _final_bar(err)
    assert f"sweep: {len(solves)} solves" in bar and "points 1/1" in bar
    assert f"round {record['rounds']}: {entry.spec.intervals}×{entry.spec.degree}" in bar
    (line,) = [line for line in err.splitlines() if line.startswith("TL ")]
    assert line.startswith("TL 0.5 effort: verified, ")
    assert f"{entry.spec.intervals}×{entry.spec.degree} intervals" in line
    assert f"{record['rounds']} refinement round" in line


def test_without_a_bar_tasks_run_as_before_and_verbose_still_prints(tmp_path, capsys):
    path = tmp_path / "quiet.sqlite"
    sweep(GRID, path, executor="serial", starts=STARTS, refine=False, verbose=True)
    err = capsys.readouterr().err
    assert "solves" not in err  # no bar
    (line,) = err.strip().splitlines()
    assert line.startswith("TL 0.5 effort: NOT verified (state error")
    assert "10×4 intervals" in line and "0 refinement rounds" in line


@pytest.mark.slow
@pytest.mark.parametrize("executor", ["local", "dask"])
def test_events_come_back_from_worker_processes(executor, tmp_path, capsys):
    """``gaitopt sweep --verbose``: the bar hears the workers' solves (at least one per pass and
    point and one per refinement round the stored gaits record), and each point gets its line."""
    if executor == "dask":
        pytest.importorskip("distributed")
    path = tmp_path / f"{executor}.sqlite"
    argv = ["sweep", "--step-length", "0.4,0.5", "--cost", "effort", "--library", str(path)]
    assert main([*argv, "--executor", executor, "--workers", "2", "--verbose"]) == 0
    err = capsys.readouterr().err
    solves = int(re.search(r"sweep: (\d+) solves", _final_bar(err)).group(1))
    with Library(path) as library:
        entries = library.query()
        rounds = sum(_rounds(e.gait()) for e in entries)
    passes = 2 * 2  # two starts per point (tasks.default_starts), each solves every point once
    assert solves >= passes + rounds and rounds >= 1
    lines = sorted(line for line in err.splitlines() if line.startswith("TL "))
    assert [line.split(":")[0] for line in lines] == ["TL 0.4 effort", "TL 0.5 effort"]
    for line, step in zip(lines, (0.4, 0.5), strict=True):
        best = min((e for e in entries if e.spec.step_length == step), key=lambda e: e.cost)
        assert f"{best.spec.intervals}×{best.spec.degree} intervals" in line and "verified" in line


def _rounds(gait) -> int:
    """The refinement rounds a gait records (none if its first mesh verified it)."""
    return (gait.verification.get("refinement") or {}).get("rounds", 0)


@pytest.mark.slow
@pytest.mark.parametrize("how", ["kill -9", "Ctrl-C"])
def test_a_sweep_with_its_bar_leaves_no_process_behind(tmp_path, how):
    """The bar's queue runs in a manager process beside the workers: it ends with the sweep
    however the sweep ends, and Ctrl-C still ends it with a summary, not a traceback."""
    import signal
    import time

    import psutil
    from test_hardening import HANG, _gaitopt, _wait_gone

    lib = str(tmp_path / "bar.sqlite")
    proc = _gaitopt("sweep", "--workers", "2", "--step-length", "0.1:0.9:0.01", "--library", lib)
    deadline, children = time.monotonic() + HANG, []
    while len(children) < 3 and time.monotonic() < deadline:  # 2 workers and the manager
        children = psutil.Process(proc.pid).children(recursive=True)
        time.sleep(0.2)
    assert len(children) >= 3, "the sweep started no workers"
    if how == "kill -9":
        proc.kill()
        proc.wait()
    else:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=HANG)
        assert proc.returncode == 130 and "interrupted; kept" in err
        assert "Traceback" not in err and "solves" in err
    assert _wait_gone([c.pid for c in children]) == []
