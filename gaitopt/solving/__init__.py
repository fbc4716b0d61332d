"""Solving: IPOPT on a gait problem, mesh refinement until verified, and turning strides.

- :mod:`~gaitopt.solving.solver` — :class:`GaitSolver`: solves, warm starts, continuation;
- :mod:`~gaitopt.solving.mesh` — hp mesh refinement driven by verification;
- :mod:`~gaitopt.solving.stride` — :class:`StrideSolver`: two-step gaits that turn;
- :mod:`~gaitopt.solving.progress` — events of solves and refinement rounds, and their listeners.
"""

from gaitopt._compat import lazy_exports

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "GaitSolver": "solver",
        "GaitError": "solver",
        "solve": "solver",
        "refine": "solver",
        "StrideSolver": "stride",
        "solve_stride": "stride",
    },
)
