"""Where a sweep's tasks run: in-process, local worker processes, or a Dask cluster.

All three have one small interface (``submit``, ``as_completed``, ``wait_any``, ``close``,
``abort``) so the pipeline does not know which it drives.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor
from concurrent.futures import as_completed as futures_as_completed
from concurrent.futures import wait as futures_wait

from gaitopt.lifetime import die_with_parent, worker_signals


class _Serial:
    """Runs each task at submit time (debugging, tests, one-core machines)."""

    def submit(self, fn, *args) -> Future:
        future: Future = Future()
        future.set_result(fn(*args))
        return future

    def as_completed(self, futures: Iterable) -> Iterator:
        return iter(list(futures))

    def wait_any(self, futures: list) -> list:
        return futures

    def close(self) -> None:
        pass

    def abort(self) -> None:
        pass


def _worker_init(parent: int) -> None:
    """Workers end with the sweep (any signal, kill -9 too) and leave Ctrl-C to it: the main
    process stops them and reports what was kept. SIGTERM ends a worker at once, even inside a
    solver's C code (see :func:`gaitopt.lifetime.worker_signals`)."""
    worker_signals()
    die_with_parent(parent)


#: Seconds stopped workers get to end before they are killed.
ABORT_SECONDS = 3.0


class _Local:
    def __init__(self, workers: int | None) -> None:
        self.pool = ProcessPoolExecutor(
            max_workers=workers or os.cpu_count(),
            initializer=_worker_init,
            initargs=(os.getpid(),),
        )
        self._aborted = False

    def submit(self, fn, *args) -> Future:
        return self.pool.submit(fn, *args)

    def as_completed(self, futures: Iterable) -> Iterator:
        return futures_as_completed(list(futures))

    def wait_any(self, futures: list) -> list:
        return list(futures_wait(futures, return_when=FIRST_COMPLETED).done)

    def close(self) -> None:
        self.pool.shutdown(wait=not self._aborted)  # stopped workers are not waited for

    def abort(self) -> None:
        """Drop queued work and stop the workers now (Ctrl-C, SIGTERM): SIGTERM, then SIGKILL
        for any still there after :data:`ABORT_SECONDS`."""
        if self._aborted:
            return
        self._aborted = True
        processes = list((self.pool._processes or {}).values())  # no public way to stop them
        for process in processes:
            process.terminate()
        self.pool.shutdown(wait=False, cancel_futures=True)
        deadline = time.monotonic() + ABORT_SECONDS
        for process in processes:
            process.join(max(0.0, deadline - time.monotonic()))
        for process in processes:
            if process.is_alive():
                process.kill()
                process.join(1.0)


class _Dask:
    """A Dask ``distributed`` cluster: tasks go to its workers, results come back here."""

    def __init__(self, scheduler: str | None, workers: int | None) -> None:
        from distributed import Client, LocalCluster

        if scheduler:
            self.cluster = None
            try:
                self.client = Client(scheduler, timeout=DASK_CONNECT_SECONDS)
            except (OSError, TimeoutError) as exc:
                raise ValueError(
                    f"--scheduler {scheduler}: no Dask scheduler answered within "
                    f"{DASK_CONNECT_SECONDS:g} s ({type(exc).__name__}); check the address"
                ) from None
        else:
            self.cluster = LocalCluster(
                n_workers=workers or os.cpu_count(), threads_per_worker=1, processes=True
            )
            self.client = Client(self.cluster)

    def submit(self, fn, *args):
        return self.client.submit(fn, *args, pure=False)

    def as_completed(self, futures: Iterable) -> Iterator:
        from distributed import as_completed

        return as_completed(list(futures))

    def wait_any(self, futures: list) -> list:
        from distributed import wait

        return list(wait(futures, return_when="FIRST_COMPLETED").done)

    def close(self, timeout: float | None = None) -> None:
        self.client.close(timeout=timeout)
        if self.cluster is not None:
            self.cluster.close(timeout=timeout)

    def abort(self) -> None:
        """Stop now: the cluster's workers and servers get :data:`ABORT_SECONDS` each."""
        self.close(ABORT_SECONDS)


#: Seconds to wait for a Dask scheduler given with ``scheduler=``.
DASK_CONNECT_SECONDS = 10.0


def make_executor(kind: str = "local", workers: int | None = None, scheduler: str | None = None):
    if kind == "serial":
        return _Serial()
    if kind == "local":
        return _Local(workers)
    if kind == "dask":
        return _Dask(scheduler, workers)
    raise ValueError(f"unknown executor {kind!r}; choose 'local', 'serial' or 'dask'")
