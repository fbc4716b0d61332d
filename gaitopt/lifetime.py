"""Child processes that end when their parent ends — whatever ends it, ``kill -9`` included.

Why: a sweep's worker processes (~180 MB each) and ``gaitopt show``'s meshcat server are children
of a command the user may stop any way they like. Python's own clean-up (``atexit``, executor
shutdown) never runs after SIGKILL, so each child takes care of itself:

- on Linux it asks the kernel for a signal when its parent dies (``prctl(PR_SET_PDEATHSIG)``);
- everywhere, a daemon thread checks every half second whether its parent is still its parent
  (an orphan is re-parented, so ``os.getppid()`` changes) and exits if not.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time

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
