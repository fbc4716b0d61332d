"""Dask workers that leave mid-sweep: which ones, and which of the sweep's tasks they held.

Why watch: when a Dask worker dies (a machine reboots, a process is killed), its scheduler runs
the tasks that worker held again on the others by itself, so the sweep's results still come back
once each and the writer stores each gait once; but the sweep should say that it happened. A
thread asks the scheduler every :data:`POLL_SECONDS` which tasks each worker holds
(``Client.processing``); a worker that disappears is recorded with the tasks it held then. A
task whose workers died under it more often than Dask allows (``KilledWorker``) is submitted
again by the sweep itself (:func:`lost_worker_error`).
"""

from __future__ import annotations

import contextlib
import threading
from typing import Any

#: Seconds between two looks at the cluster's workers.
POLL_SECONDS = 0.2


def lost_worker_error(exc: BaseException) -> bool:
    """Whether a task failed because its worker was lost (Dask's ``KilledWorker``), not because
    its own code raised: such a task is worth running again."""
    return type(exc).__name__ == "KilledWorker"


class Watch:
    """The workers of a Dask client seen to leave, with the task keys they held."""

    def __init__(self, client: Any = None) -> None:
        self.client = client
        self.lost: dict[str, list[str]] = {}
        self.failures: list[int] = []
        self._held: dict[str, list[str]] = {}
        self._stop = threading.Event()
        self._thread = None
        if client is not None:
            self._look()
            self._thread = threading.Thread(target=self._loop, name="gaitopt-watch", daemon=True)
            self._thread.start()

    @classmethod
    def of(cls, pool) -> Watch:
        """A watch on ``pool``'s Dask client, or one that sees nothing (local or serial pools)."""
        return cls(getattr(pool, "client", None))

    def _look(self) -> None:
        held = {str(w): [str(k) for k in keys] for w, keys in self.client.processing().items()}
        for worker, keys in self._held.items():
            if worker not in held and worker not in self.lost:
                self.lost[worker] = keys
        self._held = held

    def _loop(self) -> None:
        while not self._stop.wait(POLL_SECONDS):
            try:
                self._look()
            except Exception:  # the client is closing: nothing more to see
                return

    def note_failure(self, task: int) -> None:
        """Task ``task`` failed with its worker lost and is submitted again."""
        self.failures.append(task)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5)
            with contextlib.suppress(Exception):  # the client may be closing
                self._look()  # a worker lost since the last look

    def account(self, runner) -> None:
        """Count a run more (``attempts``) on the records of the tasks the lost workers held,
        which their scheduler ran again elsewhere."""
        for keys in self.lost.values():
            for key in keys:
                record = runner.keys.get(key)
                if record is not None:
                    record.attempts += 1
