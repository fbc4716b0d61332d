"""gaitopt: walking gaits for legged robots by trajectory optimization.

The package is a stack of layers, in the order data flows through them; each imports only the
layers below it (``tests/test_architecture.py`` holds that):

- :mod:`gaitopt.model` — a URDF plus its walking description (feet, symmetry, actuation, bounds),
  and Pinocchio's rigid-body algorithms as CasADi functions;
- :mod:`gaitopt.problem` — collocation schemes and the periodic hybrid gait problem (phase,
  impact, periodicity, costs, guesses);
- :mod:`gaitopt.results` — the :class:`Gait` and its file format, verification, metrics;
- :mod:`gaitopt.solving` — IPOPT on that problem, mesh refinement, turning strides;
- :mod:`gaitopt.library` — many gaits stored in SQLite; ``viz`` (a sibling package) shows them;
- :mod:`gaitopt.styles` — how a gait looks, named; :mod:`gaitopt.sweeps` — grids of gaits solved
  into a library; :mod:`gaitopt.study` — viewer studies; :mod:`gaitopt.compare` — robot designs;
- :mod:`gaitopt.cli` — the ``gaitopt`` command, one thin module per command.

Modules that moved keep their old import paths (``gaitopt.robot``, ``gaitopt.solver``, ...), see
:mod:`gaitopt._compat`.
"""

from gaitopt import _compat
from gaitopt.model.robot import Robot, RobotError, load_robot, shipped_robots
from gaitopt.model.urdf import load_model
from gaitopt.results.gait import Gait, GaitSpec

_compat.install()

__version__ = "0.1.0"

__all__ = [
    "Gait",
    "GaitError",
    "GaitProblem",
    "GaitSolver",
    "GaitSpec",
    "Grid",
    "Library",
    "Robot",
    "RobotError",
    "Stride",
    "StrideSolver",
    "SymbolicDynamics",
    "load_model",
    "load_robot",
    "refine",
    "shipped_robots",
    "solve",
    "solve_stride",
    "sweep",
    "symbolic_dynamics",
    "verify_gait",
]


#: Public names that live in heavier modules, loaded on first use: reading gait files and
#: libraries must work without CasADi or the compiled module.
_LAZY = {
    "SymbolicDynamics": "gaitopt.model.dynamics",
    "symbolic_dynamics": "gaitopt.model.dynamics",
    "GaitProblem": "gaitopt.problem.formulation",
    "GaitSolver": "gaitopt.solving.solver",
    "GaitError": "gaitopt.solving.solver",
    "solve": "gaitopt.solving.solver",
    "refine": "gaitopt.solving.solver",
    "verify_gait": "gaitopt.results.verify",
    "Stride": "gaitopt.results.stride",
    "StrideSolver": "gaitopt.solving.stride",
    "solve_stride": "gaitopt.solving.stride",
    "Library": "gaitopt.library.store",
    "Grid": "gaitopt.sweeps.grid",
    "sweep": "gaitopt.sweeps.pipeline",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'gaitopt' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
