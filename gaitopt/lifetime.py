"""How a command and its child processes end: on a signal, and when their parent ends —
whatever ends it, ``kill -9`` included.

Why: a sweep's worker processes (~180 MB each) and ``gaitopt show``'s meshcat server are children
of a command the user may stop any way they like. Python's own clean-up (``atexit``, executor
shutdown) never runs after SIGKILL, so each child takes care of itself:

- on Linux it asks the kernel for a signal when its parent dies (``prctl(PR_SET_PDEATHSIG)``);
- everywhere, a daemon thread checks every half second whether its parent is still its parent
  (an orphan is re-parented, so ``os.getppid()`` changes) and exits if not.

The command itself turns SIGINT (Ctrl-C, which a terminal sends to the whole process group) and
SIGTERM (what ``kill``, ``timeout``, systemd and container runtimes send) into :class:`Interrupted`
in its main thread (:func:`interrupt_on_signals`), so it stops its workers, keeps what is
finished, says so and exits with 128 + the signal's number (130, 143). A worker must not inherit
that handler: Python runs a handler only between bytecodes, so a worker deep in a solver's C code
would not stop until the solve returned (tens of seconds), and a worker's ``KeyboardInterrupt``
is just a failed task to a process pool, which then goes on. :func:`worker_signals` gives it the
defaults instead: Ctrl-C is left to the parent, and SIGTERM ends it at once.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator

PR_SET_PDEATHSIG = 1
#: Seconds between two looks at the parent.
POLL = 0.5


def die_with_parent(parent_pid: int | None = None) -> None:
    """End this process when ``parent_pid`` (default: the current parent) ends.

    Use it as a ``ProcessPoolExecutor`` initializer or at a child's start."""
    parent = os.getppid() if parent_pid is None else int(parent_pid)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the kernel was asked
        os._exit(1)
    thread = threading.Thread(target=_watch, args=(parent,), name="die-with-parent", daemon=True)
    thread.start()


def _watch(parent: int) -> None:
    while True:
        time.sleep(POLL)
        if os.getppid() != parent:
            os._exit(1)


# --- signals -----------------------------------------------------------------------------------
#: The signals a command ends on, with a summary of what it kept.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``signum`` says which, ``exit_status`` is 128 + its number."""

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)

    @property
    def exit_status(self) -> int:
        return 128 + self.signum


def exit_status(interrupt: BaseException) -> int:
    """The shell's status for an interrupt: 128 + its signal (a bare Ctrl-C: 130)."""
    return 128 + int(getattr(interrupt, "signum", signal.SIGINT))


def _raise_interrupted(signum: int, frame: object) -> None:
    raise Interrupted(signum)


@contextlib.contextmanager
def interrupt_on_signals() -> Iterator[None]:
    """Inside: SIGINT and SIGTERM raise :class:`Interrupted` in the main thread (elsewhere, e.g.
    in a test's thread, nothing changes: only the main thread may set handlers)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signum: signal.signal(signum, _raise_interrupted) for signum in STOP_SIGNALS}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def worker_signals() -> None:
    """A worker's signals (see the module docstring): SIGINT ignored, SIGTERM's default action."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
