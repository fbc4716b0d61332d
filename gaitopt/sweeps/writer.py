"""The sweep's one writer: the main process stores finished segments and strides in the library.

Why one writer: SQLite takes one write at a time, and workers may run on other machines; they
return gaits and the main process stores them, each in its own transaction. A gait that cannot be
stored (disk full, a damaged file) is counted with its error and the sweep goes on.
"""

from __future__ import annotations

import os
import sqlite3

from gaitopt.library.store import Library
from gaitopt.results.stride import Stride
from gaitopt.styles.descriptors import gait_descriptors
from gaitopt.sweeps.grid import Line
from gaitopt.sweeps.tasks import spec_of


def open_library(path: str | os.PathLike) -> Library:
    """The sweep's library (created if missing), storing each gait's style descriptors."""
    return Library(path, create=True, derive=gait_descriptors)


def without_derived(store: Library) -> None:
    """Store the rest without style descriptors (a sweep that was stopped stores what it holds
    while the user waits; readers compute the descriptors a gait lacks from its trajectories,
    and they are 40 % of a store: 27 of 67 ms per compass gait, measured)."""
    store.derive = None


def store_segment(store, part: Line, points: dict, bar, unstored: list[str]) -> None:
    for step_length, gaits in points.items():
        point = spec_of(part, step_length)
        for branch, gait in enumerate(gaits):
            store_or_count(unstored, store.add, gait, branch=branch, point=point)
        bar.stored(point, gaits)


def store_or_count(unstored: list[str], add, *args, **kwargs) -> None:
    """``add(*args, **kwargs)`` (a library write); a storage error (disk full, a damaged file)
    is counted in ``unstored`` with its message instead of raised, so the sweep goes on."""
    try:
        add(*args, **kwargs)
    except (sqlite3.Error, OSError, ValueError) as exc:
        unstored.append(f"{type(exc).__name__}: {exc}")


def store_line(
    store, line, strides: dict[float, list[Stride]], unstored: list[str], bar=None
) -> None:
    """Write a solved turning line into the library ``store``: each stride as branch 0 of its
    requested point (the spec asked for, before any refinement of its mesh); ``bar``, the
    sweep's progress, hears of each point."""
    for step_length, found in strides.items():
        point = spec_of(line, step_length)
        for branch, stride in enumerate(found):
            store_or_count(unstored, store.add_stride, stride, branch=branch, point=point)
        if bar is not None:
            bar.stored(point, found)
