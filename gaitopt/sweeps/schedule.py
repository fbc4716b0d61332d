"""The sweep's schedule: which tasks run, what each one waits for, and how lines split with workers.

A refined line (``refine=True``) is not refined as one chain from its first point to its last:

1. **Passes.** Coarse continuation over *pass segments* of ~``segment`` step lengths, from each
   start (:func:`gaitopt.sweeps.tasks.run_pass`); a point's candidates are its distinct coarse
   optima. They cost seconds for the whole study grid.
2. **Seed.** The line's first point is refined up from the pass's 10 intervals (cold), as a
   serial sweep refines it.
3. **Anchors.** The line is cut into *segments* (:func:`segment_count`: the more workers, the
   more segments). Each later segment's anchor, its middle point, starts from its own candidates
   on as many intervals as the seed's verified mesh, spread evenly, with the seed's smoothing
   (:func:`gaitopt.sweeps.tasks.start_on`), not from 10 intervals.
4. **Chains.** From its anchor a segment is refined down and up the line by continuation on the
   refined mesh, in two tasks that run side by side (the first segment, anchored at the seed,
   only up).
5. **Reconciliation.** Where two segments meet, lower branches are followed across, back and
   forward (:func:`gaitopt.sweeps.branches.reconcile`); a walk that crosses a whole segment
   goes on into the next. A line is stored once its reconciliation is done.

Why: refined serially, a line is one chain of dependent tasks, and the study grid's swing-angle
line (81 points, 242 s of IPOPT) bounded the sweep's wall time however many workers there were.
Started cold, a segment costs what a seed costs (8-15 refinement rounds on that line); started
at the seed's resolution it costs 1-4 rounds (measured), so segments can be short and many. The
longest chain (the critical path) is then pass → seed → anchor → half a segment → reconciliation.

That is the ``segments`` schedule. The default, ``serial``, refines each line as one chain, as
the sweeps before it did (lines still run side by side): the seed, then a continuation up the
line, one pass segment after another (:func:`chain_pieces`); a pass segment's lower branches are
followed back (:func:`gaitopt.sweeps.branches.follow_back`) beside the next one's refinement.
Why it is the default: its library is the same, gait for gait, whatever the worker count.
``segments`` reaches the same optima on other meshes (the study grid cut for 32: 291 of 324
points at the serial schedule's lowest verified cost to 0.1 %; of the other 33, re-solved on one
fine mesh, 31 are one optimum and 2 lower ones the serial schedule missed; docs/scaleout.md),
so its library depends on the worker count it was cut for.

Every task is recorded with its duration and dependencies (:mod:`gaitopt.sweeps.taskgraph`).
Coarse lines (``refine=False``) finish each pass segment on its own; a turning line is one task.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from gaitopt.results.gait import Gait
from gaitopt.sweeps.branches import (
    FinishedSegment,
    Reconciled,
    add_branch,
    by_point,
    distinct,
    finish_segment,
    follow_back,
    lowest_cost,
    reconcile,
    retry_unsolved,
)
from gaitopt.sweeps.grid import Line, segments
from gaitopt.sweeps.strides import solve_line
from gaitopt.sweeps.taskgraph import TaskGraph, TaskRecord, run_timed
from gaitopt.sweeps.tasks import run_pass, strip
from gaitopt.sweeps.writer import store_line, store_segment

#: Segments per worker and line (see :func:`segment_count`).
SEGMENTS_PER_WORKER = 2

#: The schedules a sweep can run (see the module docstring); the first is the default.
SCHEDULES = ("serial", "segments")


def segment_count(n_points: int, n_lines: int, workers: int) -> int:
    """How many segments a refined line of ``n_points`` is cut into, on ``workers`` workers
    for ``n_lines`` lines: about :data:`SEGMENTS_PER_WORKER` per worker over all lines, at least
    two (the lines of a grid differ in cost, and the costliest must not be one chain), and at
    most one per three points (an anchor and a point on either side).

    Why not more: each segment but the first costs one start on a predicted mesh more than
    continuing would (measured on the study grid's swing-angle line: ~10 s against ~3 s)."""
    most = max(1, (n_points + 1) // 3)
    wanted = math.ceil(SEGMENTS_PER_WORKER * workers / max(1, n_lines))
    return int(min(most, max(2, wanted)))


def line_cuts(lines: list[Line], workers: int, schedule: str = "segments") -> list[int]:
    """For each line, how many parts it is cut into on ``workers`` workers: segments of a
    straight line (:func:`segment_count`), runs of a turning line (each run one task whose
    first stride starts from its straight step, the others warm from the stride before, see
    :func:`gaitopt.sweeps.strides.solve_line`; strides are not reconciled: a stride point has
    one start). The ``serial`` schedule cuts no line: one part each."""
    if schedule == "serial":
        return [1] * len(lines)
    n = max(1, len(lines))
    out = []
    for line in lines:
        steps = len(line.step_lengths)
        if line.turning:
            wanted = math.ceil(SEGMENTS_PER_WORKER * workers / n)
            out.append(int(min(steps, max(1, wanted))) if workers > 1 else 1)
        else:
            out.append(segment_count(steps, n, workers))
    return out


@dataclass(frozen=True)
class Segment:
    """A run of a line's step lengths refined from one anchor point: down the line from it
    (``down``, descending) and up (``up``, ascending); either may be empty."""

    anchor: float
    down: tuple[float, ...] = ()
    up: tuple[float, ...] = ()

    @property
    def steps(self) -> tuple[float, ...]:
        return (*self.down, self.anchor, *self.up)


def cut(steps: tuple[float, ...], count: int) -> list[Segment]:
    """``steps`` (ascending) cut into ``count`` segments whose chains (down and up from each
    anchor) are as even as can be: the first segment is anchored at the line's first point and
    only goes up; the others are anchored in their middle."""
    count = max(1, min(count, (len(steps) + 1) // 3 or 1))
    chains = np.array_split(np.arange(len(steps) - count), 2 * count - 1)
    lengths = [len(c) for c in chains]
    out, i = [], 0
    for k in range(count):
        down = lengths[2 * k - 1] if k else 0
        up = lengths[2 * k]
        run = steps[i : i + down + 1 + up]
        out.append(Segment(run[down], tuple(run[:down]), tuple(run[down + 1 :])))
        i += down + 1 + up
    return out


def chain_pieces(passes: list[Line]) -> list[tuple[float, ...]]:
    """The ``serial`` schedule's one chain of a line, in the tasks it runs as: its first point
    (the seed, refined cold), the rest of its first pass segment, then each next pass segment,
    each continuing from the one before. Why in pieces: a pass segment's follow-back can start
    as soon as its points are refined, beside the next piece (as sweeps did before segments)."""
    first = passes[0].step_lengths
    pieces = [first[:1], first[1:], *(p.step_lengths for p in passes[1:])]
    return [tuple(p) for p in pieces if p]


def piece(line: Line, steps) -> Line:
    """The line restricted to ``steps`` (ascending), the points one task works on."""
    return replace(line, step_lengths=tuple(sorted(float(s) for s in steps)))


#: Seconds between two writes of a running sweep's task graph.
SAVE_SECONDS = 5.0


@dataclass
class _Job:
    record: TaskRecord
    fn: Callable
    args: tuple
    then: Callable[[Any], None]


class TaskRunner:
    """Submits tasks to an executor, records each one (:class:`TaskRecord`) and calls its
    continuation in the main process when it is back."""

    def __init__(self, pool, clock: Callable[[], float] | None = None) -> None:
        self.pool = pool
        self.graph = TaskGraph()
        self.jobs: dict[Any, _Job] = {}
        #: Records by the executor's task key (Dask futures have one), to name lost tasks.
        self.keys: dict[str, TaskRecord] = {}
        #: The task whose continuation is running (its record), for continuations that submit
        #: tasks depending on it.
        self.current: TaskRecord | None = None
        self.closed = False
        #: Where the graph is rewritten every :data:`SAVE_SECONDS` while the sweep runs.
        self.save_to = None
        self._saved = 0.0
        self._start = time.perf_counter()
        self.clock = clock or (lambda: time.perf_counter() - self._start)

    def submit(self, kind: str, label: str, deps, then: Callable, fn: Callable, *args) -> int:
        """Send ``fn(*args)`` to a worker; ``then(result)`` runs here when it is back. Returns
        the task's id (-1 once the runner is closed: nothing is sent then)."""
        if self.closed:
            return -1
        record = TaskRecord(len(self.graph.tasks), kind, label, tuple(sorted(set(deps))))
        record.submitted = self.clock()
        self.graph.tasks.append(record)
        self._send(_Job(record, fn, args, then))
        return record.id

    def _send(self, job: _Job) -> None:
        future = self.pool.submit(run_timed, job.fn, *job.args)
        self.jobs[future] = job
        key = getattr(future, "key", None)
        if key is not None:
            self.keys[str(key)] = job.record

    def resubmit(self, future) -> None:
        """Run a task again whose worker was lost (its first result never came)."""
        job = self.jobs.pop(future)
        job.record.attempts += 1
        self._send(job)

    def running(self) -> dict[Any, TaskRecord]:
        return {future: job.record for future, job in self.jobs.items()}

    def run(self, on_error: Callable[[Any, BaseException], bool] | None = None) -> None:
        """Until no task is left: wait for any, record it, run its continuation. ``on_error``
        (future, exception) returns True if it handled a failed task (e.g. resubmitted it)."""
        while self.jobs:
            for future in self.pool.wait_any(list(self.jobs)):
                try:
                    timed = future.result()
                except Exception as exc:
                    if on_error is not None and on_error(future, exc):
                        continue
                    raise
                self._done(future, timed)

    def _done(self, future, timed) -> None:
        job = self.jobs.pop(future)
        record = job.record
        record.finished = self.clock()
        record.seconds, record.cpu_seconds = timed.seconds, timed.cpu_seconds
        record.worker, record.build_seconds = timed.worker, timed.build_seconds
        self.current = record
        job.then(timed.result)
        if self.save_to is not None and self.clock() - self._saved > SAVE_SECONDS:
            self.graph.write(self.save_to)  # a sweep killed outright keeps what finished
            self._saved = self.clock()

    def drain(self) -> None:
        """After an error or Ctrl-C: take in the results of tasks that finished (their
        continuations run, but submit nothing more), so what is done can still be stored."""
        self.closed = True
        for future in list(self.jobs):
            if future.done() and not future.cancelled() and future.exception() is None:
                self._done(future, future.result())


def label(kind: str, line: Line, steps) -> str:
    cost = line.solve["cost"]
    name = cost if isinstance(cost, str) else "+".join(f"{k}*{w:g}" for k, w in cost.items())
    steps = sorted(steps)
    where = f"TL {steps[0]:.3g}" + (f"-{steps[-1]:.3g}" if len(steps) > 1 else "")
    return f"{kind} {name} {where}"


@dataclass
class _Line:
    """One refined line in flight: its plan, what is back, what waits."""

    line: Line
    passes: list[Line]
    segments: list[Segment]
    candidates: dict[float, list[Gait]] = field(default_factory=dict)
    runs: dict[int, list[list[Gait]]] = field(default_factory=dict)
    pass_ids: dict[int, list[int]] = field(default_factory=dict)
    points: dict[float, list[Gait]] = field(default_factory=dict)  # stored branches, stripped
    lowest: dict[float, Gait | None] = field(default_factory=dict)  # with solver state
    #: What the segments' own tasks left, before reconciliation: boundary jobs read these, so
    #: what they find does not depend on which other boundary job came back first.
    own: dict[float, list[Gait]] = field(default_factory=dict)
    own_lowest: dict[float, Gait | None] = field(default_factory=dict)
    predict: list[Gait] | None = None  # the seed's verified gaits, once it is back
    started: set[tuple[int, str]] = field(default_factory=set)  # (segment, piece) submitted
    tails: dict[int, list[Gait]] = field(default_factory=dict)  # anchors' verified gaits
    ids: dict[tuple[int, str], int] = field(default_factory=dict)
    done: set[tuple[int, str]] = field(default_factory=set)  # (segment, piece) back
    finished: set[int] = field(default_factory=set)  # segments whose pieces are all back
    boundary_ids: dict[int, int] = field(default_factory=dict)
    boundaries_done: set[int] = field(default_factory=set)
    #: Serial: the line's chain (:func:`chain_pieces`), the ids of the pieces submitted, the ids
    #: of the pass segments' follow-backs, and whether one is running.
    chain: list[tuple[float, ...]] = field(default_factory=list)
    chain_ids: list[int] = field(default_factory=list)
    followed: list[int] = field(default_factory=list)
    following: bool = False
    waiting: list[tuple[int, str, float, int]] = field(default_factory=list)  # frontier follows
    busy: int = 0
    stored: bool = False

    def pass_of(self, step: float) -> int:
        return next(i for i, p in enumerate(self.passes) if step in p.step_lengths)

    def costs(self, k: int, own: bool = False) -> dict[float, float | None]:
        """Segment k's lowest verified costs (``own``: as its own tasks left them)."""
        points = self.own if own else self.points
        return {s: lowest_cost(points.get(s, [])) for s in self.segments[k].steps}

    def gaits(self, k: int) -> dict[float, Gait | None]:
        """Segment k's lowest verified gaits as its own tasks left them, with solver state."""
        return {s: self.own_lowest.get(s) for s in self.segments[k].steps}


class Schedule:
    """Drives a sweep's lines through passes, seeds, anchors, chains and reconciliation (see
    the module docstring) on a :class:`TaskRunner`, storing each line once it is done."""

    def __init__(
        self, runner: TaskRunner, store, starts, checking: tuple, bar, unstored,
        schedule: str = "serial",
    ) -> None:  # fmt: skip
        self.runner, self.store, self.starts = runner, store, starts
        self.tolerance, self.refine = checking
        self.bar, self.unstored = bar, unstored
        #: The ``serial`` schedule: each refined line one chain, followed back pass segment by
        #: pass segment, not reconciled across segments (see the module docstring).
        self.serial = schedule == "serial"
        self.lines: list[_Line] = []

    # --- planning ----------------------------------------------------------------------------
    def add(self, line: Line, segment: int, count: int) -> None:
        """Plan ``line`` (``segment``: points per pass segment; ``count``: refined segments)."""
        if line.turning:  # a line of strides: each run, one task, solves, refines, verifies
            for run in np.array_split(np.array(line.step_lengths), count):
                part = piece(line, run)
                self.runner.submit(
                    "strides", label("strides", line, part.step_lengths), (),
                    lambda strides, part=part: self._strides_done(part, strides),
                    solve_line, part, self.tolerance, self.refine,
                )  # fmt: skip
            return
        state = _Line(line, segments(line, segment), cut(line.step_lengths, count))
        if self.serial:
            state.chain = chain_pieces(state.passes)
        self.lines.append(state)
        for p, part in enumerate(state.passes):
            state.runs[p] = []
            state.pass_ids[p] = []
            for guess, descending in self.starts:
                then = lambda run, state=state, p=p: self._pass_done(state, p, run)  # noqa: E731
                task = self.runner.submit(
                    "pass", label("pass", line, part.step_lengths), (), then, run_pass, part,
                    guess, descending,
                )  # fmt: skip
                state.pass_ids[p].append(task)
                state.busy += 1

    # --- continuations -----------------------------------------------------------------------
    def _strides_done(self, line: Line, strides) -> None:
        store_line(self.store, line, strides, self.unstored, self.bar)

    def _pass_done(self, state: _Line, p: int, run: list[Gait]) -> None:
        state.busy -= 1
        state.runs[p].append(run)
        if len(state.runs[p]) < len(self.starts):
            return
        found = {s: distinct(g) or [g[0]] for s, g in by_point(state.runs.pop(p)).items()}
        if not self.refine:
            state.candidates.update(found)
            self._finish_coarse(state, p)
        elif all(gaits[0].success for gaits in found.values()):
            self._candidates(state, found)
        else:  # a point no start solved is retried from its neighbours first
            state.busy += 1
            then = lambda c, state=state: self._candidates(state, c, retried=True)  # noqa: E731
            part = state.passes[p]
            self.runner.submit(
                "retry", label("retry", state.line, part.step_lengths), state.pass_ids[p], then,
                retry_unsolved, part, found,
            )  # fmt: skip

    def _candidates(self, state: _Line, found: dict, retried: bool = False) -> None:
        if retried:
            state.busy -= 1
            p = state.pass_of(next(iter(found)))
            state.pass_ids[p].append(self.runner.current.id)  # what depends on them waits for it
        state.candidates.update(found)
        self._advance(state)

    def _finish_coarse(self, state: _Line, p: int) -> None:
        """A coarse line's pass segment: verified on its mesh and stored on its own."""
        part = state.passes[p]
        cands = {s: state.candidates.pop(s) for s in part.step_lengths}

        def done(finished: FinishedSegment) -> None:
            state.busy -= 1
            store_segment(self.store, part, finished.points, self.bar, self.unstored)

        state.busy += 1
        self.runner.submit(
            "finish", label("finish", state.line, part.step_lengths), state.pass_ids[p], done,
            finish_segment, part, cands, self.tolerance, False,
        )  # fmt: skip

    def _ready(self, state: _Line, steps) -> bool:
        return all(s in state.candidates for s in steps)

    def _pass_deps(self, state: _Line, steps) -> list[int]:
        return [t for p in {state.pass_of(s) for s in steps} for t in state.pass_ids[p]]

    def _advance(self, state: _Line) -> None:
        """Submit whatever of the line's refinement can start now."""
        if self.serial:
            self._advance_chain(state)
            return
        for k, seg in enumerate(state.segments):
            if (k, "anchor") not in state.started and self._ready(state, [seg.anchor]):
                if k == 0:
                    self._submit_piece(state, k, "anchor", (seg.anchor,), [], [])
                elif state.predict is not None:
                    deps = [state.ids[(0, "anchor")]]
                    self._submit_piece(state, k, "anchor", (seg.anchor,), [], state.predict, deps)
            if k not in state.tails:
                continue
            for name, steps in (("down", seg.down), ("up", seg.up)):
                if steps and (k, name) not in state.started and self._ready(state, steps):
                    deps = [state.ids[(k, "anchor")]]
                    self._submit_piece(state, k, name, steps, state.tails[k], [], deps)

    def _submit_piece(self, state: _Line, k, name, steps, seed, predict, deps=()) -> None:
        state.started.add((k, name))
        state.busy += 1
        part = piece(state.line, steps)
        cands = {s: state.candidates[s] for s in steps}
        kind = "seed" if (k, name) == (0, "anchor") else name
        then = lambda f, state=state, k=k, name=name: self._piece_done(state, k, name, f)  # noqa: E731
        state.ids[(k, name)] = self.runner.submit(
            kind, label(kind, state.line, steps), [*deps, *self._pass_deps(state, steps)], then,
            finish_segment, part, cands, self.tolerance, True, seed, predict, name == "down",
        )  # fmt: skip

    def _piece_done(self, state: _Line, k: int, name: str, finished: FinishedSegment) -> None:
        state.busy -= 1
        state.done.add((k, name))
        state.points.update(finished.points)
        state.lowest.update(finished.lowest)
        state.own.update(finished.points)
        state.own_lowest.update(finished.lowest)
        if name == "anchor" or self.serial:
            state.tails[k] = finished.tail
            if k == 0:
                state.predict = finished.tail
        self._advance(state)
        if self.serial:
            self._follow_back(state)
        elif all((k, n) in state.done for n in self._pieces(state, k)):
            self._segment_done(state, k)
        self._maybe_store(state)

    def _pieces(self, state: _Line, k: int) -> list[str]:
        seg = state.segments[k]
        return ["anchor"] + [n for n, s in (("down", seg.down), ("up", seg.up)) if s]

    # --- reconciliation ----------------------------------------------------------------------
    def _segment_done(self, state: _Line, k: int) -> None:
        state.finished.add(k)
        for b in (k, k + 1):  # the boundaries before and after segment k
            if b not in state.boundary_ids and self._boundary_ready(state, b):
                self._submit_boundary(state, b)

    def _boundary_ready(self, state: _Line, b: int) -> bool:
        sides = [j for j in (b - 1, b) if 0 <= j < len(state.segments)]
        return all(j in state.finished for j in sides)

    def _segment_ids(self, state: _Line, k: int) -> list[int]:
        return [state.ids[(k, n)] for n in self._pieces(state, k)]

    def _submit_boundary(self, state: _Line, b: int) -> None:
        """Boundary ``b``: between segments b-1 and b (0: before the first, K: after the last);
        back from segment b into b-1, forward from b-1 into b."""
        n = len(state.segments)
        back_from = state.gaits(b) if b < n else {}
        behind = state.costs(b - 1, own=True) if b > 0 else {}
        forward_from = state.gaits(b - 1) if b > 0 else {}
        ahead = state.costs(b, own=True) if b < n else {}
        deps = [i for j in (b - 1, b) if 0 <= j < n for i in self._segment_ids(state, j)]
        steps = [*behind, *ahead, *back_from, *forward_from]
        then = lambda r, state=state, b=b: self._reconciled(state, b, r)  # noqa: E731
        state.busy += 1
        state.boundary_ids[b] = self.runner.submit(
            "reconcile", label("reconcile", state.line, steps), deps, then, reconcile,
            state.line, self.tolerance, back_from, behind, forward_from, ahead,
        )  # fmt: skip

    def _reconciled(self, state: _Line, b: int | None, result: Reconciled) -> None:
        state.busy -= 1
        if b is not None:
            state.boundaries_done.add(b)
        for s, gaits in result.found.items():
            for gait in gaits:
                state.points[s] = add_branch(state.points.get(s, []), strip(gait))
                best = state.lowest.get(s)
                if best is None or gait.cost < best.cost:
                    state.lowest[s] = gait
        for s in result.frontier:
            k = next(j for j, seg in enumerate(state.segments) if s in seg.steps)
            towards = k - 1 if s == state.segments[k].steps[0] else k + 1
            if 0 <= towards < len(state.segments):
                way = "back" if towards < k else "forward"
                state.waiting.append((towards, way, s, self.runner.current.id))
        self._follow_waiting(state)
        self._maybe_store(state)

    def _follow_waiting(self, state: _Line) -> None:
        """Walks that crossed a whole segment go on into segment k beyond it, from the gait
        they ended on, once both boundary jobs of segment k are done (its costs are then the
        ones to beat)."""
        keep = []
        for k, way, s, after in state.waiting:
            if not {k, k + 1} <= state.boundaries_done:
                keep.append((k, way, s, after))
                continue
            gait, costs = {s: state.lowest.get(s)}, state.costs(k)
            args = (gait, costs, {}, {}) if way == "back" else ({}, {}, gait, costs)
            deps = [after, state.boundary_ids[k], state.boundary_ids[k + 1]]
            then = lambda r, state=state: self._reconciled(state, None, r)  # noqa: E731
            state.busy += 1
            self.runner.submit(
                "follow", label("follow", state.line, [s, *costs]), deps, then, reconcile,
                state.line, self.tolerance, *args,
            )  # fmt: skip
        state.waiting = keep

    # --- the serial schedule -----------------------------------------------------------------
    def _advance_chain(self, state: _Line) -> None:
        """Serial: the chain's next piece, once the one before it is back (it continues from
        that piece's last verified gaits) and its passes are."""
        i = len(state.chain_ids)
        if i == len(state.chain) or (i and i - 1 not in state.tails):
            return
        if not self._ready(state, state.chain[i]):
            return
        name, seed = ("anchor", []) if i == 0 else ("up", state.tails[i - 1])
        self._submit_piece(state, i, name, state.chain[i], seed, [], state.chain_ids[-1:])
        state.chain_ids.append(state.ids[(i, name)])

    def _follow_back(self, state: _Line) -> None:
        """Serial: the next pass segment's lower branches followed back into it and into the
        pass segment before it (whose costs include what its own follow-back found), once its
        points are refined and the follow-back before it is back, as the sweeps before the
        ``segments`` schedule did."""
        i = len(state.followed)
        if state.following or i == len(state.passes):
            return
        part = state.passes[i]
        if not all(s in state.own_lowest for s in part.step_lengths):
            return
        lowest = {s: state.own_lowest[s] for s in part.step_lengths}
        before = state.passes[i - 1].step_lengths if i else ()
        behind = {s: lowest_cost(state.points.get(s, [])) for s in before} or None
        pieces = [t for t, p in zip(state.chain_ids, state.chain, strict=False)
                  if set(p) & set(part.step_lengths)]  # fmt: skip
        then = lambda found, state=state: self._followed_back(state, found)  # noqa: E731
        state.busy += 1
        state.following = True
        state.followed.append(
            self.runner.submit(
                "follow", label("follow", state.line, part.step_lengths),
                [*pieces, *state.followed[-1:]], then, follow_back, part, lowest,
                self.tolerance, behind,
            )
        )  # fmt: skip

    def _followed_back(self, state: _Line, found: dict[float, Gait]) -> None:
        state.busy -= 1
        state.following = False
        for s, gait in found.items():
            state.points[s] = add_branch(state.points.get(s, []), gait)
        self._follow_back(state)
        self._maybe_store(state)

    def _maybe_store(self, state: _Line) -> None:
        n = len(state.segments)
        if self.serial:
            reconciled = len(state.followed) == len(state.passes) and not state.following
        else:
            reconciled = len(state.boundaries_done) == n + 1
        done = reconciled and not state.waiting and state.busy == 0
        if done and not state.stored:
            self.store_line(state)

    def store_line(self, state: _Line) -> None:
        state.stored = True
        store_segment(self.store, state.line, dict(sorted(state.points.items())), self.bar,
                      self.unstored)  # fmt: skip

    def store_held(self) -> None:
        """On an error or Ctrl-C: every refined point finished so far is stored all the same."""
        for state in self.lines:
            if not state.stored and state.points:
                held = {s: g for s, g in sorted(state.points.items()) if g}
                store_segment(self.store, piece(state.line, held), held, self.bar, self.unstored)
                state.stored = True
