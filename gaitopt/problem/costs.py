"""Running costs of a gait: named integrands, summed with weights the solver can change per solve.

A cost term is ``∫_0^T L dt`` with ``L`` an expression at one point of the trajectory. The study's
four styles are built in by name; a researcher adds their own with
``problem.add_cost(name, fn)`` where ``fn(t, x, u, lam)`` returns a CasADi scalar (x = [q; v]).
Terms are weighted by solver parameters, so one built problem serves every cost mix.

Built-in terms (the study's cost set {q_sw, q̇_sw², 100, ‖u‖²}):

- ``swing-angle``: the swing leg's absolute angle from the vertical in the walking frame's
  sagittal plane, ``asin((hip_x − foot_x) / ℓ)`` from the swing leg's own hip (ℓ its length; see
  :meth:`gaitopt.model.kinematics.Kinematics.swing_leg`); for the compass this is exactly the
  study's q_sw, for other robots the angle of a straight leg with the foot's fore-aft offset.
- ``swing-velocity``: that angle's rate, squared.
- ``constant``: 100, i.e. 100 × step time (fast steps).
- ``effort``: ‖u‖², the squared actuator torques.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca

from gaitopt.model.kinematics import Kinematics


@dataclass
class Point:
    """Symbols at one trajectory point, and the kinematics a cost may need."""

    t: ca.SX
    q: ca.SX
    v: ca.SX
    a: ca.SX
    u: ca.SX
    lam: ca.SX
    kinematics: Kinematics

    @property
    def x(self) -> ca.SX:
        return ca.vertcat(self.q, self.v)


def _swing_angle(p: Point) -> ca.SX:
    return p.kinematics.swing_leg(p.q, p.v)[0]


def _swing_velocity(p: Point) -> ca.SX:
    return p.kinematics.swing_leg(p.q, p.v)[1] ** 2


def _constant(p: Point) -> ca.SX:
    return ca.SX(100.0)


def _effort(p: Point) -> ca.SX:
    return ca.sumsqr(p.u)


BUILTIN_COSTS: dict[str, Callable[[Point], ca.SX]] = {
    "swing-angle": _swing_angle,
    "swing-velocity": _swing_velocity,
    "constant": _constant,
    "effort": _effort,
}


def as_point_function(fn: Callable) -> Callable[[Point], ca.SX]:
    """Accept ``fn(point)`` or the documented user form ``fn(t, x, u, lam)``."""
    params = [
        p
        for p in inspect.signature(fn).parameters.values()
        if p.default is inspect.Parameter.empty and p.kind is not p.VAR_KEYWORD
    ]
    if len(params) == 1:
        return fn
    if len(params) == 4:
        return lambda p: fn(p.t, p.x, p.u, p.lam)
    raise TypeError(
        f"a cost or constraint must take (t, x, u, lam) or (point); {fn!r} takes {len(params)} "
        "arguments"
    )


def cost_weights(cost: str | dict[str, float], names: list[str]) -> dict[str, float]:
    """Normalize a cost choice (a name, or {name: weight}) against the problem's term names."""
    chosen = {cost: 1.0} if isinstance(cost, str) else dict(cost)
    unknown = [k for k in chosen if k not in names]
    if unknown:
        raise ValueError(
            f"unknown cost {', '.join(map(repr, unknown))}; choose from {', '.join(names)}"
        )
    if not chosen:
        raise ValueError(f"no cost chosen; choose from {', '.join(names)}")
    return {name: float(chosen.get(name, 0.0)) for name in names}
