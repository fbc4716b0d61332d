"""How much memory a process's IPOPT solvers may hold, and which ones to let go.

Why: an IPOPT solver of an SX problem holds its derivative functions (gradient, constraint
Jacobian, exact Lagrangian Hessian), and for a 3D robot they are large. Measured on core_biped
(one solve each, resident memory added): 0.3 GB at 20 intervals, 0.6 GB at 40, and 1.0 GB and
1.9 GB with every style term registered. A solver is kept for re-use, since a rebuild costs seconds;
a sweep worker keeps one per mesh size it refined on and per cost family. The core prototype's
comparison sweep (four costs and six recipes, 2 workers) had one worker killed by the kernel at
13 GB. So each process keeps its solvers while its resident memory is under a budget, and past it
releases the least recently used ones (never the one in use). A released solver is rebuilt when
it is needed again: the same problem, the same results.

The budget is ``GAITOPT_SOLVER_MEMORY_GB`` if set, else :data:`SHARE` of the machine's memory
divided by its CPUs (a worker per CPU is what sweeps run). Only Linux reports a process's resident
memory cheaply (``/proc/self/statm``); elsewhere nothing is released.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import weakref
from collections import OrderedDict
from typing import Protocol

#: Share of the machine's memory that the processes, one per CPU, may hold in solvers.
SHARE = 0.6


class Releasable(Protocol):
    def release(self) -> None:
        """Drop the built IPOPT solvers (they are rebuilt on next use)."""


#: Owners of built solvers, least recently used first: id -> weak reference.
_HELD: OrderedDict[int, weakref.ref] = OrderedDict()


def budget_bytes() -> float | None:
    """This process's budget (bytes), or None where it cannot be measured."""
    given = os.environ.get("GAITOPT_SOLVER_MEMORY_GB")
    if given:
        return float(given) * 1e9
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return None
    return SHARE * total / max(1, os.cpu_count() or 1)


def resident_bytes() -> float | None:
    """This process's resident memory (bytes), or None where it cannot be read cheaply."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return float(pages * os.sysconf("SC_PAGE_SIZE"))


def used(owner: Releasable) -> None:
    """``owner`` (a solver whose IPOPT solvers are built) is in use: the most recent now."""
    key = id(owner)
    if key in _HELD:
        _HELD.move_to_end(key)
    else:
        _HELD[key] = weakref.ref(owner, lambda _, key=key: _HELD.pop(key, None))


def built(owner: Releasable, measure=resident_bytes, budget=budget_bytes) -> list[Releasable]:
    """``owner`` has built a solver: mark it used, and while the process is over its budget,
    release the least recently used other owners. Returns those released (for tests)."""
    used(owner)
    limit, released = budget(), []
    if limit is None:
        return released
    while (size := measure()) is not None and size > limit:
        victim = next((r() for k, r in _HELD.items() if k != id(owner) and r() is not None), None)
        if victim is None:
            break
        _HELD.pop(id(victim), None)
        victim.release()
        released.append(victim)
        _trim()
    return released


def _trim() -> None:
    """Hand freed memory back to the system (glibc keeps it otherwise); a no-op elsewhere."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6").malloc_trim(0)
