"""The model: a robot as data, and its dynamics.

- :mod:`~gaitopt.model.urdf` — URDF/xacro files to Pinocchio models, validated;
- :mod:`~gaitopt.model.description` — the ``robot.toml`` a URDF needs to walk (feet, actuation,
  symmetry, bounds);
- :mod:`~gaitopt.model.robot` — :class:`Robot`, the two together, and :func:`load_robot`;
- :mod:`~gaitopt.model.symmetry` — the left/right mirror map and its checks;
- :mod:`~gaitopt.model.configuration` — configuration spaces: charts, manifold defects, turns;
- :mod:`~gaitopt.model.dynamics` — Pinocchio's algorithms as CasADi functions (the compiled
  ``gaitopt._pinocchio_casadi``), cached; :mod:`~gaitopt.model.codegen` compiles them to C;
- :mod:`~gaitopt.model.kinematics` — feet and hip as CasADi expressions.
"""

from gaitopt._compat import lazy_exports

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "Robot": "robot",
        "load_robot": "robot",
        "shipped_robots": "robot",
        "RobotError": "errors",
        "RobotDescription": "description",
        "Bounds": "description",
        "load_model": "urdf",
        "symbolic_dynamics": "dynamics",
        "SymbolicDynamics": "dynamics",
    },
)
