"""The sweep's task graph (critical path, replays) and the schedule that cuts lines for workers."""

import json
import math
import random

import networkx as nx
import pytest

from gaitopt.sweeps.schedule import cut, segment_count
from gaitopt.sweeps.taskgraph import TaskGraph, TaskRecord, critical_path, replay, work_seconds


def _graph(durations: dict[int, float], deps: dict[int, tuple[int, ...]]) -> list[TaskRecord]:
    return [
        TaskRecord(i, "t", f"task {i}", deps.get(i, ()), seconds=s) for i, s in durations.items()
    ]


#: A hand-made graph: two passes, a seed after the first, two anchors after the seed, chains
#: after each anchor, a reconciliation after the chains (durations in seconds).
HAND = {0: 1.0, 1: 2.0, 2: 30.0, 3: 12.0, 4: 10.0, 5: 9.0, 6: 14.0, 7: 8.0, 8: 0.5}
HAND_DEPS = {2: (0,), 3: (2, 1), 4: (2,), 5: (3,), 6: (4,), 7: (3, 4), 8: (5, 6, 7)}


def _networkx_longest(tasks: list[TaskRecord]) -> float:
    """The longest path computed by networkx: each task's duration on the edges into it, from
    a source joined to every task."""
    g = nx.DiGraph()
    for t in tasks:
        g.add_edge("source", t.id, weight=t.seconds)
        for d in t.deps:
            g.add_edge(d, t.id, weight=t.seconds)
    return nx.dag_longest_path_length(g, weight="weight")


def test_the_critical_path_is_the_longest_chain_of_waiting_tasks():
    tasks = _graph(HAND, HAND_DEPS)
    seconds, chain = critical_path(tasks)
    # by hand: 0 -> 2 -> 4 -> 6 -> 8 = 1 + 30 + 10 + 14 + 0.5
    assert seconds == pytest.approx(55.5) and chain == [0, 2, 4, 6, 8]
    assert seconds == pytest.approx(_networkx_longest(tasks))
    rng = random.Random(7)
    for _ in range(20):  # random DAGs: deps only on lower ids
        n = rng.randint(1, 40)
        durations = {i: rng.uniform(0.1, 20) for i in range(n)}
        deps = {i: tuple(rng.sample(range(i), rng.randint(0, min(i, 3)))) for i in range(n)}
        tasks = _graph(durations, deps)
        seconds, chain = critical_path(tasks)
        assert seconds == pytest.approx(_networkx_longest(tasks))
        assert seconds == pytest.approx(sum(durations[i] for i in chain))
        assert all(chain[k - 1] in deps[chain[k]] for k in range(1, len(chain)))


def test_a_replay_on_one_worker_takes_the_sum_and_on_many_the_critical_path():
    tasks = _graph(HAND, HAND_DEPS)
    assert replay(tasks, 1) == pytest.approx(sum(HAND.values())) == work_seconds(tasks)
    assert replay(tasks, 100) == pytest.approx(critical_path(tasks)[0])
    # two workers, by hand: 0 [0,1] and 1 [0,2]; 2 [1,31]; 3 [31,43] and 4 [31,41]; 6 [41,55];
    # 5 [43,52]; 7 [43,51] waits for a free worker until 52 -> [52,60]; 8 [60,60.5]
    assert replay(tasks, 2) == pytest.approx(60.5)
    rng = random.Random(3)
    for _ in range(30):  # Graham's bounds hold for every list schedule
        n = rng.randint(1, 60)
        durations = {i: rng.uniform(0.1, 10) for i in range(n)}
        deps = {i: tuple(rng.sample(range(i), rng.randint(0, min(i, 2)))) for i in range(n)}
        tasks = _graph(durations, deps)
        work, cp = work_seconds(tasks), critical_path(tasks)[0]
        for w in (1, 2, 3, 8, 32):
            t = replay(tasks, w)
            assert max(work / w, cp) - 1e-9 <= t <= work / w + (1 - 1 / w) * cp + 1e-9
    with pytest.raises(ValueError, match="workers"):
        replay(tasks, 0)


def test_a_cycle_or_an_unknown_dependency_is_refused():
    with pytest.raises(ValueError, match="cycle"):
        critical_path(_graph({0: 1.0, 1: 1.0}, {0: (1,), 1: (0,)}))
    with pytest.raises(ValueError, match="unknown task 5"):
        replay(_graph({0: 1.0}, {0: (5,)}), 2)


def test_a_task_graph_reads_back_what_it_wrote(tmp_path):
    graph = TaskGraph(_graph(HAND, HAND_DEPS), {"workers": 2, "wall_seconds": 61.0})
    path = graph.write(tmp_path / "lib.sqlite.tasks.jsonl")
    again = TaskGraph.read(path)
    assert again.meta == {"workers": 2, "wall_seconds": 61.0}
    assert [t.to_dict() for t in again.tasks] == [t.to_dict() for t in graph.tasks]
    assert again.critical_path_seconds == pytest.approx(55.5)
    (tmp_path / "other.jsonl").write_text(json.dumps({"format": "something else"}) + "\n")
    with pytest.raises(ValueError, match="other.jsonl: not a sweep task graph"):
        TaskGraph.read(tmp_path / "other.jsonl")


def test_lines_are_cut_into_even_chains_around_their_anchors():
    steps = tuple(round(0.1 + 0.01 * i, 2) for i in range(81))
    for count in (1, 2, 3, 8, 27):
        parts = cut(steps, count)
        assert len(parts) == count
        assert [s for p in parts for s in p.steps] == list(steps)  # every point once, in order
        assert parts[0].anchor == steps[0] and not parts[0].down  # the seed: the first point
        chains = [len(parts[0].up)] + [n for p in parts[1:] for n in (len(p.down), len(p.up))]
        assert max(chains) - min(chains) <= 1  # the chains a segment is refined along
    assert len(cut(steps, 100)) == 27  # an anchor and a point either side at least
    assert [p.steps for p in cut((0.5,), 3)] == [(0.5,)]


def test_more_workers_cut_lines_finer():
    counts = [segment_count(81, 4, w) for w in (1, 2, 8, 32, 128)]
    assert counts == sorted(counts) and counts[0] == 2 and counts[-1] == 27
    assert segment_count(2, 1, 64) == 1  # too short to cut


def test_more_workers_than_tasks_are_capped_and_said_once(tmp_path, capsys):
    """One point has two passes (two starts) and one refinement piece: 64 workers are cut to
    the two the sweep can use, and the CLI says so in one line."""
    from gaitopt.cli import main

    path = tmp_path / "one.sqlite"
    argv = ["sweep", "--step-length", "0.5", "--cost", "effort", "--workers", "64",
            "--library", str(path), "--json"]  # fmt: skip
    assert main(argv) == 0
    out, err = capsys.readouterr()
    said = [line for line in err.splitlines() if "--workers 64" in line]
    assert said == [
        "gaitopt sweep: --workers 64: this sweep has at most 2 tasks at a time, so it runs on 2 "
        "workers"
    ]
    report = json.loads(out.strip().splitlines()[-1])
    assert report["workers"] == 2 and report["n_verified"] == 1
    graph = TaskGraph.read(report["tasks_file"])
    assert {t.kind for t in graph.tasks} >= {"pass", "seed"}
    assert len({t.worker for t in graph.tasks}) <= 2  # no more worker processes than that
    assert report["work_seconds"] == pytest.approx(work_seconds(graph.tasks))


#: Seconds after which a sweep that should have ended is taken to hang (a guard, not a target).
HANG = 1800.0


def _kill_a_busy_worker(client, sweeping) -> tuple[str, int]:
    """Kill (SIGKILL) a Dask worker once it has held the same sweep task for a second, so the
    sweep has seen it hold it; its address and process id."""
    import os
    import signal
    import time

    pids = client.run(os.getpid)
    seen: dict[str, tuple[str, float]] = {}
    deadline = time.monotonic() + HANG
    while time.monotonic() < deadline and sweeping.is_alive():
        now = time.monotonic()
        for worker, keys in client.processing().items():
            key = sorted(keys)[0] if keys else None
            if key is None or seen.get(worker, (None, 0))[0] != key:
                seen[worker] = (key, now)
            elif now - seen[worker][1] > 1.0 and worker in pids:
                os.kill(pids[worker], signal.SIGKILL)
                return worker, pids[worker]
        time.sleep(0.1)
    raise AssertionError("no worker held a task long enough to be killed")


@pytest.mark.slow
def test_a_dask_worker_lost_mid_sweep_has_its_tasks_run_again(tmp_path):
    """A worker killed while it runs a task: the scheduler runs its tasks on the other, every
    point is solved and stored once, with the same gaits as a sweep that lost nothing, and the
    report names the lost worker."""
    import sqlite3
    import threading

    pytest.importorskip("distributed")
    from distributed import Client, LocalCluster

    from gaitopt.library.store import Library
    from gaitopt.sweeps.grid import Grid
    from gaitopt.sweeps.pipeline import sweep

    grid = Grid(step_length=(0.47, 0.48, 0.49, 0.5, 0.51), cost=("effort",))
    path = tmp_path / "lost.sqlite"
    out = {}
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True) as cluster,
        Client(cluster) as client,
    ):
        sweeping = threading.Thread(
            target=lambda: out.update(
                report=sweep(
                    grid,
                    path,
                    executor="dask",
                    scheduler=cluster.scheduler_address,
                    schedule="segments",
                )  # fmt: skip
            )
        )
        sweeping.start()
        victim, pid = _kill_a_busy_worker(client, sweeping)
        sweeping.join(HANG)
    report = out["report"]
    assert report.lost_workers == [victim] and report.resubmitted >= 1
    assert any("lost" in note and victim in note for note in report.notes)
    assert report.n_verified == report.n_total == 5
    with sqlite3.connect(path) as db:
        rows = db.execute("SELECT point, branch, COUNT(*) FROM gaits GROUP BY point, branch")
        assert all(n == 1 for _, _, n in rows)
    graph = TaskGraph.read(report.tasks_file)
    again = [t for t in graph.tasks if t.attempts > 1]
    assert again and all(not t.worker.endswith(f":{pid}") for t in again)  # run elsewhere
    calm = sweep(grid, tmp_path / "calm.sqlite", executor="serial", parallelism=2,
                 schedule="segments")  # fmt: skip
    assert calm.n_verified == 5

    def costs(p):
        with Library(p) as lib:
            return sorted((e.spec.step_length, e.branch, round(e.cost, 6)) for e in lib.query())

    assert costs(path) == costs(tmp_path / "calm.sqlite")


# --- the schedule's bookkeeping, on a landscape of two branches (no solver) -------------------
from dataclasses import dataclass, field, replace  # noqa: E402

#: Branch "low" exists up to this step length; "high" everywhere.
LOW_ENDS = 0.25


@dataclass
class FakeGait:
    step_length: float
    branch: str
    warm: object = "state"
    success: bool = True
    verified: bool = True
    verification: dict = field(default_factory=dict)

    @property
    def cost(self) -> float:
        return (5.0 if self.branch == "low" else 10.0) + self.step_length

    @property
    def step_time(self) -> float:
        return 2.0 if self.branch == "low" else 1.0


class FakeSolver:
    def continue_from(self, spec, here, tolerance, budget=None, engine=None):
        if here.branch == "low" and spec.step_length > LOW_ENDS + 1e-9:
            return None  # the low branch ends there
        return FakeGait(spec.step_length, here.branch)


def _fake_finish(anchors):
    from gaitopt.sweeps.branches import FinishedSegment

    def finish(line, candidates, tolerance, refine, seed=(), predict=(), descending=False):
        steps = sorted(candidates, reverse=descending)
        branch = seed[0].branch if seed else anchors.get(steps[0], "high")
        gaits = {s: FakeGait(s, branch if s <= LOW_ENDS + 1e-9 else "high") for s in steps}
        stored = {s: [replace(g, warm=None)] for s, g in gaits.items()}  # as finish_segment does
        return FinishedSegment(stored, [gaits[steps[-1]]], gaits)

    return finish


class FakeStore:
    def __init__(self):
        self.rows = {}

    def add(self, gait, branch=0, point=None):
        key = (round(point.step_length, 4), branch)
        assert key not in self.rows, f"{key} stored twice"
        self.rows[key] = gait


def test_a_lower_branch_one_segment_found_spreads_across_the_line_once(monkeypatch):
    """Only the fourth segment's anchor lands on the low branch; reconciliation walks it back
    across three segments to the seed and forward to where it ends, and every point is stored
    once, its lowest branch first."""
    from gaitopt.sweeps.grid import Grid

    steps = tuple(round(0.10 + 0.01 * i, 2) for i in range(21))
    (line,) = Grid(step_length=steps, cost=("effort",)).lines()
    anchors = {cut(steps, 5)[3].anchor: "low"}
    store = FakeStore()
    runner = _drive(monkeypatch, "segments", anchors, store, [(line, 20, 5)])
    assert sorted({s for s, _ in store.rows}) == list(steps)
    for s in steps:
        first = store.rows[(s, 0)]
        assert first.branch == ("low" if s <= LOW_ENDS + 1e-9 else "high"), s
        assert first.warm is None  # stored without solver state
    kinds = [t.kind for t in runner.graph.tasks]
    assert kinds.count("seed") == 1 and kinds.count("anchor") == 4
    assert kinds.count("reconcile") == 6  # one per boundary, the line's two ends included
    assert kinds.count("follow") == 2  # the walk back went on into two more segments
    follows = [t for t in runner.graph.tasks if t.kind == "follow"]
    assert all(len(t.deps) == 3 for t in follows)  # the walk before, both boundaries beyond


class FakeLinesStore(FakeStore):
    """:class:`FakeStore` for several lines: rows by (cost name, step length, branch)."""

    def add(self, gait, branch=0, point=None):
        key = (point.cost_name, round(point.step_length, 4), branch)
        assert key not in self.rows, f"{key} stored twice"
        self.rows[key] = gait


def _drive(monkeypatch, kind: str, anchors: dict, store, adds):
    """Run the ``kind`` schedule on the two-branch landscape (no solver) for ``adds``, each a
    (line, pass segment, segment count), storing into ``store``; the finished runner."""
    import gaitopt.sweeps.branches as br
    import gaitopt.sweeps.schedule as sc
    from gaitopt.results.verify import DEFAULT_TOLERANCE
    from gaitopt.sweeps.executors import make_executor
    from gaitopt.sweeps.report import progress_bar

    monkeypatch.setattr(br, "solver_for", lambda line: FakeSolver())
    monkeypatch.setattr(sc, "finish_segment", _fake_finish(anchors))
    monkeypatch.setattr(
        sc, "run_pass", lambda part, guess, down: [FakeGait(s, "high") for s in part.step_lengths]
    )
    runner = sc.TaskRunner(make_executor("serial"))
    schedule = sc.Schedule(runner, store, [(0.64, False)], (DEFAULT_TOLERANCE, True),
                           progress_bar(0, False), [], kind)  # fmt: skip
    for line, segment, count in adds:
        schedule.add(line, segment, count)
    runner.run()
    return runner


def _fake_schedule(monkeypatch, kind: str, anchors: dict, lines, count: int):
    """``lines`` driven through the ``kind`` schedule as cut for ``count`` workers: the store
    it filled and the task graph."""
    from gaitopt.sweeps.schedule import line_cuts

    store = FakeLinesStore()
    cuts = line_cuts(lines, count, kind)
    adds = [(line, 10, n) for line, n in zip(lines, cuts, strict=True)]
    return store, _drive(monkeypatch, kind, anchors, store, adds).graph


def _assert_one_chain_per_line(graph: TaskGraph, costs, passes: int) -> None:
    """Each line is refined as one chain: the seed, then the continuation up the line in a piece
    per pass segment, each waiting for the one before; a follow-back per pass segment, each
    waiting for the one before and for a piece of the chain; nothing is anchored or
    reconciled; the critical path runs on one line."""
    for cost in costs:
        tasks = sorted(
            (t for t in graph.tasks if t.kind != "pass" and f" {cost} " in t.label),
            key=lambda t: t.id,
        )
        chain = [t for t in tasks if t.kind in ("seed", "up")]
        follows = [t for t in tasks if t.kind == "follow"]
        assert [t.kind for t in chain] == ["seed", *["up"] * passes] and len(follows) == passes
        for run in (chain, follows):
            assert all(a.id in b.deps for a, b in zip(run, run[1:], strict=False))
        assert all({t.id for t in chain} & set(f.deps) for f in follows)
        assert len(tasks) == len(chain) + len(follows)
    assert not {"anchor", "down", "reconcile"} & {t.kind for t in graph.tasks}
    _, path = critical_path(graph.tasks)
    assert len({t.label.split()[1] for t in graph.tasks if t.id in path}) == 1


def test_the_serial_schedule_refines_each_line_as_one_chain(monkeypatch):
    """Two lines of 21 points (two pass segments each) on 8 workers: ``serial`` cuts no line.
    Each line's refinement is one chain (seed, the continuation up the line pass segment by
    pass segment, the follow-backs of its pass segments one after another), with no anchors and
    no reconciliation; its critical path stays on one line; and it stores the same points and
    branches as ``segments`` where every start lands on the same branch."""
    from gaitopt.sweeps.grid import Grid, segments
    from gaitopt.sweeps.schedule import line_cuts

    steps = tuple(round(0.10 + 0.01 * i, 2) for i in range(21))
    lines = list(Grid(step_length=steps, cost=("effort", "constant")).lines())
    assert line_cuts(lines, 8, "serial") == [1, 1] and min(line_cuts(lines, 8)) > 1
    passes = len(segments(lines[0], 10))
    assert passes >= 2
    serial, graph = _fake_schedule(monkeypatch, "serial", {}, lines, 8)
    _assert_one_chain_per_line(graph, ("effort", "constant"), passes)
    segmented, graph = _fake_schedule(monkeypatch, "segments", {}, lines, 8)
    assert {"anchor", "reconcile"} <= {t.kind for t in graph.tasks}
    assert len(serial.rows) == 2 * len(steps) and sorted(serial.rows) == sorted(segmented.rows)
    assert {k: g.branch for k, g in serial.rows.items()} == {
        k: g.branch for k, g in segmented.rows.items()
    }


@pytest.mark.slow
def test_serial_and_segments_reach_the_same_refined_optima_on_a_smooth_line(tmp_path):
    """Two refined lines of five points (one optimum each, no nearby rival), at the default
    tolerance: ``serial`` and ``segments`` cut for 4 workers verify every point with the same
    lowest cost to 0.1 %, and ``serial``'s task graph is one chain per line."""
    from gaitopt.library.store import Library
    from gaitopt.sweeps.grid import Grid
    from gaitopt.sweeps.pipeline import sweep

    costs = ("effort", "constant")
    grid = Grid(step_length=(0.3, 0.32, 0.34, 0.36, 0.38), cost=costs)
    lowest, reports = {}, {}
    for kind in ("serial", "segments"):
        path = tmp_path / f"{kind}.sqlite"
        reports[kind] = sweep(grid, path, executor="serial", starts=[(0.64, False)],
                              schedule=kind, parallelism=4)  # fmt: skip
        assert reports[kind].n_verified == reports[kind].n_total == 10
        with Library(path) as lib:
            found: dict = {}
            for e in lib.query(verified=True):
                key = (e.spec.cost_name, e.spec.step_length)
                found[key] = min(found.get(key, math.inf), e.cost)
            lowest[kind] = found
    assert lowest["serial"].keys() == lowest["segments"].keys() and len(lowest["serial"]) == 10
    assert lowest["serial"] == pytest.approx(lowest["segments"], rel=1e-3)
    _assert_one_chain_per_line(TaskGraph.read(reports["serial"].tasks_file), costs, 1)
    segmented = TaskGraph.read(reports["segments"].tasks_file)
    assert {"anchor", "reconcile"} <= {t.kind for t in segmented.tasks}


def test_an_anchors_candidates_on_one_branch_start_once(monkeypatch):
    """An anchor's pass candidates near one another in step time are one optimum once refined:
    the first one's start is reused for the second; a candidate on another branch (another
    step time) starts on its own."""
    import gaitopt.sweeps.tasks as tasks
    from gaitopt.sweeps.grid import Grid

    class Solver:
        def verify(self, gait, engine, tolerance):
            gait.verification["verified"] = gait.verified

    starts = []

    def start_on(solver, coarse, model, tolerance, budget=None):
        starts.append(coarse)
        return FakeGait(coarse.step_length, coarse.branch)

    monkeypatch.setattr(tasks, "solver_for", lambda line: Solver())
    monkeypatch.setattr(tasks, "start_on", start_on)
    (line,) = Grid(step_length=(0.3,), cost=("effort",)).lines()
    coarse = [FakeGait(0.3, b, warm=None, verified=False) for b in ("high", "high", "low")]
    model = FakeGait(0.1, "high")
    out = tasks.verify_many(line, coarse, None, True, (), [model])
    assert starts == [coarse[0], coarse[2]]  # one start per branch
    assert out[1] is out[0] and out[2] is not out[0] and out[2].branch == "low"
    assert all(g.verified for g in out)


def test_a_serial_sweep_bound_by_its_longest_line_says_what_segments_are_for():
    """A serial task graph shaped like the study grid's (work 184 s, a swing-angle chain of
    seed and continuations 114 s): on 2 workers its work bounds it (no note); on 32 its chain
    does (a note naming --schedule segments); a segments sweep, one on a single worker, or a
    sweep of single points (no chain of continuations) gets none."""
    from gaitopt.sweeps.pipeline import schedule_note

    def graph(kinds_seconds):
        tasks = [TaskRecord(i, k, f"{k} {i}", (i - 1,) if i else (), s)
                 for i, (k, s) in enumerate(kinds_seconds)]  # fmt: skip
        return TaskGraph(tasks=tasks)

    chain = [("pass", 1.0), ("seed", 11.0), ("up", 50.0), ("up", 52.0)]
    study = graph(chain)
    study.tasks += [TaskRecord(4 + i, "up", f"other {i}", (), 17.5) for i in range(4)]
    assert schedule_note("serial", 2, study) is None  # 184 s of work, 114 s of chain
    note = schedule_note("serial", 32, study)
    assert "--schedule segments" in note and "114 s of the 184 s of work on 32 workers" in note
    assert schedule_note("segments", 32, study) is None
    assert schedule_note("serial", 1, study) is None
    assert schedule_note("serial", 32, graph([("pass", 1.0), ("seed", 20.0)])) is None
