"""gaitopt: walking gaits for legged robots by trajectory optimization.

The pieces, in the order data flows through them:

- :mod:`gaitopt.robot` — a URDF plus its walking description (feet, symmetry, actuation, bounds);
- :mod:`gaitopt.dynamics` — Pinocchio's rigid-body algorithms as CasADi functions;
- :mod:`gaitopt.transcription` — collocation schemes (trapezoidal, Hermite–Simpson, LGR);
- :mod:`gaitopt.problem` — the periodic hybrid gait problem (phase, impact, periodicity, costs);
- :mod:`gaitopt.solver` — IPOPT on that problem, warm starts;
- :mod:`gaitopt.gait` — the result and its file format; :mod:`gaitopt.verify` checks it;
- :mod:`gaitopt.library` — stores of many gaits; ``viz`` (a sibling package) shows them.
"""

from gaitopt.gait import Gait, GaitSpec
from gaitopt.robot import Robot, RobotError, load_model, load_robot, shipped_robots

__version__ = "0.1.0"

__all__ = [
    "Gait",
    "GaitSpec",
    "Robot",
    "RobotError",
    "SymbolicDynamics",
    "load_model",
    "load_robot",
    "shipped_robots",
    "symbolic_dynamics",
]


def __getattr__(name: str):
    """Load the symbolic dynamics (CasADi, the compiled module) only when asked for: reading gait
    files and libraries must work without them."""
    if name in ("SymbolicDynamics", "symbolic_dynamics"):
        from gaitopt import dynamics

        return getattr(dynamics, name)
    raise AttributeError(f"module 'gaitopt' has no attribute {name!r}")
