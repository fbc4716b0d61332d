"""Sweeps: a grid of gait problems solved by continuation, multi-start, in parallel, into a library.

- :mod:`~gaitopt.sweeps.grid` — :class:`Grid` and its lines and segments;
- :mod:`~gaitopt.sweeps.tasks` — what workers run: passes, verification and refinement;
- :mod:`~gaitopt.sweeps.branches` — distinct optima per point, lower branches followed back;
- :mod:`~gaitopt.sweeps.strides` — turning lines (two-step strides);
- :mod:`~gaitopt.sweeps.executors` — in-process, local processes or Dask;
- :mod:`~gaitopt.sweeps.writer` — the one process that writes the library;
- :mod:`~gaitopt.sweeps.pipeline` — :func:`sweep`: how segments flow from passes to the library;
- :mod:`~gaitopt.sweeps.report` — what a sweep left: report, summary table;
- :mod:`~gaitopt.sweeps.progress` — the bar of solves and refinement rounds, from any worker.
"""

from gaitopt._compat import lazy_exports

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "Grid": "grid",
        "Line": "grid",
        "STUDY_COSTS": "grid",
        "STUDY_STEP_LENGTHS": "grid",
        "sweep": "pipeline",
        "SweepInterrupted": "pipeline",
        "SweepReport": "report",
        "summary_table": "report",
        "make_executor": "executors",
    },
    fallback=("grid", "pipeline", "branches", "tasks", "report", "executors", "writer"),
)
