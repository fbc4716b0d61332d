"""A sweep's task graph: what each worker task took and waited for, its critical path, and replays.

Why record it: a sweep's wall time on W workers is bounded below by two numbers, the work
(the sum of all task durations, divided by W) and the critical path (the longest chain of tasks
that had to wait for one another), and which one binds says whether more workers help. The
sweep writes one record per task (:class:`TaskRecord`) to a sidecar file next to its library
(:func:`tasks_path`, JSON lines); :func:`replay` schedules the recorded graph on any number of
workers to predict the wall time there (``bench/bench_scaleout.py``).

Nothing here solves anything: it reads and writes records, so the bench and the tests use it
without CasADi.
"""

from __future__ import annotations

import heapq
import json
import os
import socket
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

#: The sidecar's format, written in its first line.
FORMAT = "gaitopt-sweep-tasks/1"


@dataclass
class TaskRecord:
    """One worker task of a sweep.

    ``seconds`` and ``cpu_seconds`` are measured in the worker around the task's function (what
    the task cost, whatever the queue); ``submitted`` and ``finished`` are seconds since the sweep
    started, seen by the main process (what waiting cost). ``deps`` are the ids of the tasks whose
    results it needed before it could be submitted."""

    id: int
    kind: str
    label: str
    deps: tuple[int, ...] = ()
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    worker: str = ""
    submitted: float = 0.0
    finished: float = 0.0
    #: How many times it was submitted: more than 1 when a worker was lost under it.
    attempts: int = 1
    #: Problem builds inside the task (seconds): a fresh worker pays them again.
    build_seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["deps"] = list(self.deps)
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TaskRecord:
        known = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        known["deps"] = tuple(int(i) for i in known.get("deps", ()))
        return cls(**known)


@dataclass
class Timed:
    """A task's result with what the worker measured around it (see :func:`run_timed`)."""

    result: Any
    seconds: float
    cpu_seconds: float
    worker: str
    build_seconds: float = 0.0


def worker_name() -> str:
    """Which worker ran a task: host and process (a Dask worker on another machine differs)."""
    return f"{socket.gethostname()}:{os.getpid()}"


def run_timed(fn: Callable, *args: Any) -> Timed:
    """``fn(*args)`` in a worker, with its wall, CPU and build seconds measured there.

    Why in the worker: a duration seen by the main process includes the time the task queued
    and the result travelled, which belongs to the schedule, not to the task."""
    from gaitopt.solving.solver import build_seconds as builds  # in the worker only

    start, cpu, built = time.perf_counter(), time.process_time(), builds()
    result = fn(*args)
    return Timed(
        result,
        time.perf_counter() - start,
        time.process_time() - cpu,
        worker_name(),
        builds() - built,
    )


@dataclass
class TaskGraph:
    """The records of one sweep run, with the run's facts (workers, wall time)."""

    tasks: list[TaskRecord] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def work_seconds(self) -> float:
        return work_seconds(self.tasks)

    @property
    def critical_path_seconds(self) -> float:
        return critical_path(self.tasks)[0]

    def write(self, path: str | os.PathLike) -> Path:
        """The whole graph as JSON lines: a header, then one line per task (atomic replace)."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "w", encoding="utf-8") as out:
            out.write(json.dumps({"format": FORMAT, **self.meta}) + "\n")
            for task in self.tasks:
                out.write(json.dumps(task.to_dict()) + "\n")
        os.replace(tmp, path)
        return path

    @classmethod
    def read(cls, path: str | os.PathLike) -> TaskGraph:
        """A graph written by :meth:`write` (raises ``ValueError`` naming the file if it is not
        one)."""
        path = Path(path)
        with open(path, encoding="utf-8") as f:
            lines = [json.loads(line) for line in f if line.strip()]
        if not lines or lines[0].get("format") != FORMAT:
            raise ValueError(f"{path}: not a sweep task graph (no {FORMAT!r} header)")
        meta = {k: v for k, v in lines[0].items() if k != "format"}
        return cls([TaskRecord.from_dict(d) for d in lines[1:]], meta)


def tasks_path(library: str | os.PathLike) -> Path:
    """Where a sweep into ``library`` writes its task graph: beside it, ``<library>.tasks.jsonl``."""
    library = Path(library)
    return library.with_name(library.name + ".tasks.jsonl")


def work_seconds(tasks: Iterable[TaskRecord]) -> float:
    """The sum of the tasks' durations: the sweep's wall time on one worker."""
    return float(sum(t.seconds for t in tasks))


def _order(tasks: list[TaskRecord]) -> list[TaskRecord]:
    """``tasks`` in an order where each comes after its dependencies (raises on a cycle or on a
    dependency that is not in the graph)."""
    by_id = {t.id: t for t in tasks}
    waiting = {t.id: len(set(t.deps)) for t in tasks}
    users: dict[int, list[int]] = {t.id: [] for t in tasks}
    for t in tasks:
        for d in set(t.deps):
            if d not in by_id:
                raise ValueError(f"task {t.id} ({t.label}) depends on unknown task {d}")
            users[d].append(t.id)
    ready = sorted(i for i, n in waiting.items() if n == 0)
    out = []
    while ready:
        i = ready.pop()
        out.append(by_id[i])
        for u in users[i]:
            waiting[u] -= 1
            if waiting[u] == 0:
                ready.append(u)
    if len(out) != len(tasks):
        raise ValueError("the task graph has a cycle")
    return out


def critical_path(tasks: Iterable[TaskRecord]) -> tuple[float, list[int]]:
    """The longest chain of tasks, each waiting for the one before it: its seconds (the sum of
    its tasks' durations) and its task ids, first to last. The wall time on any number of
    workers is at least this."""
    tasks = list(tasks)
    finish: dict[int, float] = {}
    via: dict[int, int | None] = {}
    for t in _order(tasks):
        before = max(t.deps, key=lambda d: finish[d], default=None)
        finish[t.id] = t.seconds + (finish[before] if before is not None else 0.0)
        via[t.id] = before
    if not finish:
        return 0.0, []
    last = max(finish, key=finish.get)
    chain = [last]
    while via[chain[-1]] is not None:
        chain.append(via[chain[-1]])
    return finish[last], chain[::-1]


def replay(tasks: Iterable[TaskRecord], workers: int) -> float:
    """The wall time of the recorded graph on ``workers`` workers, by list scheduling: a task is
    ready once its dependencies are done, and each free worker takes the ready task that became
    ready first (ties: the lower id), as the sweep's executors take tasks in the order they
    were submitted. Durations are the recorded ones (each task's build time as it was).

    Why a replay and not work / W: a schedule's wall time is bounded by its critical path and
    its widths as well as by its work, and the replay meets all three."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    tasks = _order(list(tasks))
    by_id = {t.id: t for t in tasks}
    waiting = {t.id: len(set(t.deps)) for t in tasks}
    users: dict[int, list[int]] = {t.id: [] for t in tasks}
    for t in tasks:
        for d in set(t.deps):
            users[d].append(t.id)
    ready = [(0.0, t.id) for t in tasks if waiting[t.id] == 0]
    heapq.heapify(ready)
    running: list[tuple[float, int]] = []  # (finish time, id)
    now = end = 0.0
    while ready or running:
        while ready and len(running) < workers:
            at, i = heapq.heappop(ready)
            heapq.heappush(running, (max(now, at) + by_id[i].seconds, i))
        now, i = heapq.heappop(running)
        end = max(end, now)
        for u in users[i]:
            waiting[u] -= 1
            if waiting[u] == 0:
                heapq.heappush(ready, (now, u))
    return end
