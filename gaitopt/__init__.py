"""gaitopt: walking gaits for legged robots by trajectory optimization.

The pieces, in the order data flows through them:

- :mod:`gaitopt.robot` — a URDF plus its walking description (feet, symmetry, actuation, bounds);
- :mod:`gaitopt.dynamics` — Pinocchio's rigid-body algorithms as CasADi functions
  (:mod:`gaitopt.codegen` compiles them to C on demand);
- :mod:`gaitopt.transcription` — collocation schemes (trapezoidal, Hermite–Simpson, LGR);
- :mod:`gaitopt.problem` — the periodic hybrid gait problem (phase, impact, periodicity), with
  :mod:`gaitopt.kinematics` (feet and hip), :mod:`gaitopt.costs` and :mod:`gaitopt.guess`;
- :mod:`gaitopt.solver` — IPOPT on that problem, warm starts; :mod:`gaitopt.stride` — turning
  gaits, periodic over two steps;
- :mod:`gaitopt.gait` — the result and its file format; :mod:`gaitopt.verify` checks it;
- :mod:`gaitopt.library` and :mod:`gaitopt.sweep` — many gaits, stored (turning lines of a sweep:
  :mod:`gaitopt.stride_sweep`); :mod:`gaitopt.metrics`
  describes them, :mod:`gaitopt.styles` names their styles; ``viz`` (a sibling package) shows them.
"""

from gaitopt.gait import Gait, GaitSpec
from gaitopt.robot import Robot, RobotError, load_model, load_robot, shipped_robots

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
    "SymbolicDynamics": "gaitopt.dynamics",
    "symbolic_dynamics": "gaitopt.dynamics",
    "GaitProblem": "gaitopt.problem",
    "GaitSolver": "gaitopt.solver",
    "GaitError": "gaitopt.solver",
    "solve": "gaitopt.solver",
    "refine": "gaitopt.solver",
    "verify_gait": "gaitopt.verify",
    "Stride": "gaitopt.stride",
    "StrideSolver": "gaitopt.stride",
    "solve_stride": "gaitopt.stride",
    "Library": "gaitopt.library",
    "Grid": "gaitopt.sweep",
    "sweep": "gaitopt.sweep",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'gaitopt' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
