"""Gaits made to a style: cost terms from the descriptors and Laban Effort qualities.

The study only searched its four costs for styles; here a style is asked for. Each term is a running
cost registered on a :class:`~gaitopt.problem.formulation.GaitProblem` with its public extension API
(``add_cost``), so its weight is a per-solve parameter like the study's costs, and a sweep can
vary it. Terms are normalised like the descriptors (leg length ℓ, weight m g, gravity g), so one
weight means about the same on every robot. A term with a minus sign rewards what its opposite
penalises; the problem's torque, velocity and step-time bounds keep it finite.

Effort qualities (``--effort light,sustained=2,free``), each times its gain (:data:`GAINS`):

- Weight: ``light`` ∫((λ_N - m g)/(m g))² dt (the ground carries the body evenly, no heavy
  push or landing: the study's effort cost already keeps torques soft), ``strong`` its negative;
- Time: ``sustained`` ∫(θ̈ ℓ/g)² dt (small swing-leg angular accelerations), ``sudden`` its
  negative;
- Flow: ``free`` ∫‖a_foot‖²/g² dt (the swing foot's own acceleration: an ongoing, unchecked
  path), ``bound`` its negative;
- Space: ``direct`` ∫ ż_foot²/(g ℓ) dt (no detours up or down), ``indirect`` its negative.

Style terms used by the recipes: ``style-lift`` ∫(z_foot/ℓ)² dt (keep the swing foot near the
ground), ``style-leisure`` ∫ -1 dt = -T (slow), ``style-quick`` ∫ 1 dt = T (fast), ``style-reach``
∫ -(x_foot - x_hip)/ℓ dt (swing the foot far forward, past where it lands), ``style-swing``
∫ -θ̇² ℓ/g dt (keep the swing leg moving: several swings).

A label's recipe (:data:`RECIPES`) is a cost mix over these terms and the study's costs;
``gaitopt solve --style LABEL`` solves with it and reports whether the gait got that label
(:func:`gaitopt.styles.rules.fit`: its best by a margin). A recipe cannot make every step length
fit its label: lope is a long stride, shuffle a small step (see ``docs/styles.md`` for where each
recipe gives its label).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING

import casadi as ca

from gaitopt.styles import rules

if TYPE_CHECKING:  # pragma: no cover
    from gaitopt.problem.costs import Point
    from gaitopt.problem.formulation import GaitProblem

#: Effort qualities by factor: each pair's second is the first's negative.
FACTORS = {
    "weight": ("light", "strong"),
    "time": ("sustained", "sudden"),
    "flow": ("free", "bound"),
    "space": ("direct", "indirect"),
}
EFFORTS = {q: f"laban-{q}" for pair in FACTORS.values() for q in pair}

#: Gains of the Effort terms: each is about as large as the study's effort cost (~10) at the
#: reference gait (compass, TL 0.5 m, effort), so an Effort weight of 1 matters about as much.
GAINS = {"laban-light": 100.0, "laban-sustained": 2.5, "laban-free": 3.0, "laban-direct": 70.0}

#: Cost mixes that make a gait look like a label (weights found on the compass, 20 LGR
#: intervals, the slow styles at 40; the lift weight is large because ∫(z/ℓ)² dt is small next to
#: ∫‖u‖² dt). Each gives its label from a cold start at these step lengths (m): drag 0.3 (the
#: study's swing-velocity cost keeps the foot down and the step at its time bound), lope 0.6-0.7,
#: saunter 0.4, shuffle 0.2-0.3, skim 0.3, stagger 0.3-0.4.
RECIPES: dict[str, dict[str, float]] = {
    "drag": {"swing-velocity": 1.0, "style-lift": 1000.0},
    "lope": {"effort": 1.0, "style-quick": 100.0},
    "saunter": {"effort": 1.0, "style-reach": 300.0, "style-leisure": 20.0},
    "shuffle": {"effort": 1.0, "style-lift": 10000.0},
    "skim": {"effort": 1.0, "style-lift": 1000.0, "style-quick": 100.0},
    "stagger": {"effort": 1.0, "style-leisure": 100.0},
}


def _terms(robot) -> dict[str, Callable[[Point], ca.SX]]:
    """Every style and Effort term for ``robot``, normalised by its scales."""
    from gaitopt.styles.descriptors import scales

    s = scales(robot)
    ell, g, weight = s["leg_length"], s["g"], s["weight"]

    def foot_acceleration(p: Point) -> ca.SX:
        k = p.kinematics
        return k.contact_jacobian(k.swing, p.q) @ p.a + k.contact_drift(k.swing, p.q, p.v)

    def foot_height_rate(p: Point) -> ca.SX:
        return p.kinematics.velocity(p.kinematics.swing, p.q, p.v)[2]

    def swing_acceleration(p: Point) -> ca.SX:
        k = p.kinematics
        rate = k.swing_leg(p.q, p.v)[1]
        return ca.jtimes(rate, p.q, k.configuration_rate(p.q, p.v)) + ca.jtimes(rate, p.v, p.a)

    positive = {
        "laban-light": lambda p: ((p.lam[-1] - weight) / weight) ** 2,
        "laban-sustained": lambda p: (swing_acceleration(p) * ell / g) ** 2,
        "laban-free": lambda p: ca.sumsqr(foot_acceleration(p)) / g**2,
        "laban-direct": lambda p: foot_height_rate(p) ** 2 / (g * ell),
    }
    out: dict[str, Callable] = {}
    for factor in FACTORS.values():
        name = EFFORTS[factor[0]]
        fn = positive[name]
        out[name] = lambda p, fn=fn, gain=GAINS[name]: gain * fn(p)
        out[EFFORTS[factor[1]]] = lambda p, fn=fn, gain=GAINS[name]: -gain * fn(p)

    def lift(p: Point) -> ca.SX:
        return (p.kinematics.position(p.kinematics.swing, p.q)[2] / ell) ** 2

    def reach(p: Point) -> ca.SX:
        k = p.kinematics
        return -(k.position(k.swing, p.q)[0] - k.position(k.hip, p.q)[0]) / ell

    def swing(p: Point) -> ca.SX:
        return -(p.kinematics.swing_leg(p.q, p.v)[1] ** 2) * (ell / g)

    out.update(
        {
            "style-lift": lift,
            "style-leisure": lambda p: ca.SX(-1.0),
            "style-quick": lambda p: ca.SX(1.0),
            "style-reach": reach,
            "style-swing": swing,
        }
    )
    return out


TERMS: tuple[str, ...] = (
    *EFFORTS.values(),
    "style-lift",
    "style-leisure",
    "style-quick",
    "style-reach",
    "style-swing",
)


def add_terms(problem: GaitProblem, names: Iterable[str] | None = None) -> GaitProblem:
    """Register the style and Effort terms ``names`` (None: every one) on an unbuilt problem
    (those it lacks); returns it.

    Why a subset: every registered term is in the NLP's exact Hessian whatever its weight, and
    the Effort terms that differentiate the swing leg's rate are large there. Measured on
    core_biped at 40 intervals, one solve: 0.6 GB of solver memory without style terms, 1.9 GB
    with all of them; a sweep line of one recipe needs only that recipe's terms."""
    wanted = None if names is None else set(names)
    for name, fn in _terms(problem.robot).items():
        if name not in problem.costs and (wanted is None or name in wanted):
            problem.add_cost(name, fn)
    return problem


def used_terms(cost: str | dict[str, float]) -> tuple[str, ...]:
    """The style and Effort terms a cost choice names (with a weight), sorted."""
    names = [cost] if isinstance(cost, str) else [k for k, w in cost.items() if w]
    return tuple(sorted(n for n in names if n in TERMS))


def parse_effort(text: str | None) -> dict[str, float]:
    """``"light,sustained=2,free"`` → ``{"laban-light": 1, "laban-sustained": 2, ...}``."""
    out: dict[str, float] = {}
    chosen: dict[str, str] = {}
    for item in filter(None, (t.strip() for t in (text or "").split(","))):
        name, sep, value = item.partition("=")
        name = name.strip().lower()
        if name not in EFFORTS:
            raise ValueError(
                f"unknown Effort quality {name!r}; choose from {', '.join(EFFORTS)} "
                "(optionally with a weight, e.g. light=2)"
            )
        try:
            weight = float(value) if sep else 1.0
        except ValueError:
            raise ValueError(f"Effort weight of {name!r} must be a number, got {value!r}") from None
        if not weight > 0:
            raise ValueError(f"Effort weight of {name!r} must be > 0, got {weight}")
        factor = next(f for f, pair in FACTORS.items() if name in pair)
        if factor in chosen and chosen[factor] != name:
            raise ValueError(f"Effort {factor}: choose {chosen[factor]} or {name}, not both")
        chosen[factor] = name
        out[EFFORTS[name]] = weight
    return out


def recipe(style: str) -> dict[str, float]:
    """The cost mix of a label (a clear error for a label without one)."""
    name = rules.label(style).name
    if name not in RECIPES:
        raise ValueError(
            f"style label {name!r} has no synthesis recipe; recipes exist for "
            f"{', '.join(RECIPES)} (add one to gaitopt.styles.synthesis.RECIPES, or use --effort)"
        )
    return dict(RECIPES[name])


def style_cost(
    style: str | None = None,
    effort: str | dict[str, float] | None = None,
    base: str | dict[str, float] = "effort",
) -> dict[str, float]:
    """The cost mix for a style and/or Effort qualities: the label's recipe (or ``base``) plus the
    Effort terms."""
    cost = recipe(style) if style else ({base: 1.0} if isinstance(base, str) else dict(base))
    extra = parse_effort(effort) if isinstance(effort, str | type(None)) else dict(effort)
    for name, weight in extra.items():
        cost[name] = cost.get(name, 0.0) + weight
    return cost


def solve_style(
    robot="compass",
    step_length: float = 0.5,
    style: str | None = None,
    effort: str | dict[str, float] | None = None,
    *,
    scheme: str = "lgr",
    intervals: int | None = 20,
    degree: int = 4,
    **options,
):
    """One gait made to a style (see the module docstring), verified and refined like any gait
    (``options``: bounds, ``tolerance``, ``refine``, ... of :meth:`GaitSolver.solve`); finer
    meshes keep the style terms (:meth:`GaitProblem.with_mesh` carries them)."""
    from gaitopt.problem.formulation import GaitProblem
    from gaitopt.solving.solver import GaitSolver

    problem = add_terms(GaitProblem(robot, scheme, intervals, degree))
    return GaitSolver(problem).solve(step_length, style_cost(style, effort), **options)
