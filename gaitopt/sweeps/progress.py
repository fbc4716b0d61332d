"""A sweep's progress: a bar that advances with every solve, refinement rounds included, and one
``--verbose`` line per finished point.

Why events from the workers: a sweep's time goes into refinement, which runs inside a worker's
task (:func:`gaitopt.sweeps.branches.finish_segment`); a bar that counted finished points sat still
for a minute while a segment refined, then jumped. Each task therefore runs listening
(:func:`gaitopt.solving.progress.listening`) to its own solves, and their events travel back to
the main process:

- ``serial``: the task runs in the main process; events go straight to the bar;
- ``local``: through a :class:`multiprocessing.Manager` queue (its proxy pickles into the task's
  arguments), drained by a thread of the main process;
- ``dask``: as the workers' events of a topic (``Worker.log_event``), which the client hears
  through :meth:`distributed.Client.subscribe_topic`.

The bar counts solves (every IPOPT solve is one :class:`~gaitopt.solving.progress.Solve` or
:class:`~gaitopt.solving.progress.RefinementRound` event; a sweep's total is not known before it
runs) and shows, after them, the points stored so far and the last refinement round: its step
length and cost, mesh and worst state error. Progress is best effort: an event that cannot be
sent is dropped, never a gait.
"""

from __future__ import annotations

import contextlib
import functools
import os
import signal
import sys
import threading
import uuid
from typing import Any

from gaitopt.lifetime import die_with_parent
from gaitopt.solving.progress import Finished, RefinementRound, from_dict, listening, to_dict

#: tqdm's layout: solves done, time, rate, then the postfix (points and the last round).
BAR_FORMAT = "{desc}: {n_fmt} solves [{elapsed}, {rate_fmt}{postfix}]"


class SweepProgress:
    """The main process's side: the bar (``bar``), the ``verbose`` lines, the events' way back
    from the workers of ``executor`` (see the module docstring)."""

    def __init__(self, points: int, bar: bool, verbose: bool = False, executor: str = "serial"):
        self.points, self.done, self.solves = int(points), 0, 0
        self.verbose, self.executor = bool(verbose), executor
        self.last: RefinementRound | None = None
        self._lock = threading.Lock()
        self._bar = _tqdm() if bar else None
        self._transport: _Transport | None = None
        self._show()

    # --- the workers' side of it ---------------------------------------------------------------
    def watch(self, pool):
        """``pool`` whose tasks report their solves to this bar (``pool`` itself without one)."""
        if self._bar is None:
            return pool
        self._transport = _transport(self.executor, pool, self.hear)
        return _Reporting(pool, self._transport.channel)

    def hear(self, values: dict[str, Any]) -> None:
        """One event from a task (:func:`gaitopt.solving.progress.to_dict` form)."""
        event = from_dict(values)
        if not isinstance(event, Finished):  # a solve or a round: IPOPT's iterations are not asked
            return
        with self._lock:
            self.solves += 1
            if isinstance(event, RefinementRound):
                self.last = event
            self._show(advance=1)

    # --- the main process's side -------------------------------------------------------------
    def stored(self, point, found: list) -> None:
        """A point's gaits (or strides) were stored: count it, and with ``verbose`` say how it
        ended."""
        with self._lock:
            self.done += 1
            self._show()
            if self.verbose:
                self._write(point_line(point, found))

    def update(self, n: int = 1) -> None:
        """``n`` points stored (the old bar's interface)."""
        with self._lock:
            self.done += int(n)
            self._show()

    def close(self) -> None:
        if self._transport is not None:
            self._transport.close()
        if self._bar is not None:
            self._bar.close()

    def postfix(self) -> str:
        """Points stored, then the last refinement round: ``TL 0.43 swing-angle round 4: 64×4,
        error 2.1e-03``."""
        text = f"points {self.done}/{self.points}"
        last = self.last
        if last is not None:
            error = "-" if last.max_state_error is None else f"{last.max_state_error:.1e}"
            text += (
                f", TL {last.step_length:g} {last.cost} round {last.round}: "
                f"{last.intervals}×{last.degree}, error {error}"
            )
        return text

    def _show(self, advance: int = 0) -> None:
        if self._bar is not None:
            self._bar.set_postfix_str(self.postfix(), refresh=not advance)
            if advance:
                self._bar.update(advance)

    def _write(self, line: str) -> None:
        if self._bar is not None:
            self._bar.write(line, file=sys.stderr)
        else:
            print(line, file=sys.stderr, flush=True)


def _tqdm():
    from tqdm import tqdm

    return tqdm(desc="sweep", unit="solve", bar_format=BAR_FORMAT, smoothing=0.1)


# --- one line per point ----------------------------------------------------------------------
def point_line(point, found: list) -> str:
    """How a point ended: its best gait (or stride), verified or why not, mesh, state error and
    refinement rounds; ``point`` is its spec."""
    head = f"TL {point.step_length:g} {point.cost_name}"
    if point.turning:
        head += f" turning {point.turning:g}"
    if not found:
        return f"{head}: nothing stored"
    best = next((g for g in found if g.verified), found[0])
    gait = best.steps[0] if hasattr(best, "steps") else best
    branches = f", {len(found)} branches" if len(found) > 1 else ""
    if not best.success:
        return f"{head}: did not converge ({best.status}){branches}"
    ver = gait.verification
    error = ver.get("max_state_error")
    rounds = (ver.get("refinement") or {}).get("rounds", 0)
    facts = (
        f"cost {best.cost:.6g}, {gait.spec.intervals}×{gait.spec.degree} intervals, state error "
        + ("-" if error is None else f"{error:.2e}")
        + f", {rounds} refinement round{'s' * (rounds != 1)}{branches}"
    )
    if best.verified:
        return f"{head}: verified, {facts}"
    reasons = "; ".join(ver.get("verified_reasons") or []) or "not held to a tolerance"
    return f"{head}: NOT verified ({reasons}), {facts}"


# --- tasks that report -------------------------------------------------------------------------
def run_reporting(channel, fn, *args):
    """``fn(*args)`` (a sweep's task, in a worker), its solves' events sent to ``channel``."""
    with listening(channel.put):
        return fn(*args)


class _Reporting:
    """An executor whose tasks report through ``channel`` (everything else is the executor's)."""

    def __init__(self, pool, channel) -> None:
        self._pool, self._channel = pool, channel

    def submit(self, fn, *args):
        return self._pool.submit(functools.partial(run_reporting, self._channel, fn), *args)

    def __getattr__(self, name: str):
        return getattr(self._pool, name)


class _Transport:
    """How events come back: ``channel`` (sent with each task) and what ``close`` ends."""

    channel: Any

    def close(self) -> None:
        pass


def _transport(executor: str, pool, hear) -> _Transport:
    if executor == "local":
        return _QueueTransport(hear)
    if executor == "dask":
        return _DaskTransport(pool.client, hear)
    return _DirectTransport(hear)


class _Direct:
    """A channel into this very process (the serial executor runs tasks here)."""

    def __init__(self, hear) -> None:
        self.hear = hear

    def put(self, event) -> None:
        self.hear(to_dict(event))


class _DirectTransport(_Transport):
    def __init__(self, hear) -> None:
        self.channel = _Direct(hear)


class _Queued:
    """A channel through a manager's queue (its proxy pickles into a worker's task)."""

    def __init__(self, queue) -> None:
        self.queue = queue

    def put(self, event) -> None:
        with contextlib.suppress(OSError, EOFError):  # the sweep is ending: progress is
            self.queue.put(to_dict(event))  # not worth a gait


class _QueueTransport(_Transport):
    """A :class:`multiprocessing.managers.SyncManager` queue, drained by a thread of ours."""

    def __init__(self, hear) -> None:
        from multiprocessing.managers import SyncManager

        self.manager = SyncManager()
        self.manager.start(_manager_init, (os.getpid(),))
        self.queue = self.manager.Queue()
        self.channel = _Queued(self.queue)
        self.thread = threading.Thread(
            target=self._drain, args=(hear,), name="sweep-progress", daemon=True
        )
        self.thread.start()

    def _drain(self, hear) -> None:
        while True:
            try:
                values = self.queue.get()
            except (OSError, EOFError):
                return
            if values is None:
                return
            hear(values)

    def close(self) -> None:
        with contextlib.suppress(OSError, EOFError):
            self.queue.put(None)
        self.thread.join(5.0)
        self.manager.shutdown()


def _manager_init(parent: int) -> None:
    """The queue's manager ends with the sweep and leaves Ctrl-C to it, as the workers do."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)


class _Topic:
    """A channel to the Dask client: the worker's events of one topic."""

    def __init__(self, topic: str) -> None:
        self.topic = topic

    def put(self, event) -> None:
        from distributed import get_worker

        with contextlib.suppress(ValueError, OSError):  # not on a worker, or no scheduler
            get_worker().log_event(self.topic, to_dict(event))


class _DaskTransport(_Transport):
    def __init__(self, client, hear) -> None:
        self.client, self.topic = client, f"gaitopt-progress-{uuid.uuid4().hex}"
        self.channel = _Topic(self.topic)
        client.subscribe_topic(self.topic, lambda event: hear(_without_worker(event[1])))

    def close(self) -> None:
        if self.client.status == "running":  # the executor may have closed its client first
            self.client.unsubscribe_topic(self.topic)


def _without_worker(values: dict[str, Any]) -> dict[str, Any]:
    """A Dask event's message as it was sent (the scheduler adds the worker's address)."""
    return {k: v for k, v in values.items() if k != "worker"}
