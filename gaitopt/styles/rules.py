"""Label rules: a gait's descriptors → how well a walking verb fits it, 0–1, with a short reason.

A rule is a conjunction of clauses, each a linear ramp over one descriptor (or a style metric,
see :data:`gaitopt.styles.descriptors.STYLE_METRICS`): a "high" clause scores 0 at or below ``zero``
and 1 at or above ``one``; a "low" clause is the same ramp with ``one < zero``. The rule's score is
the geometric mean of its clauses' scores, so a gait fits a label only if it fits every clause,
and a clause half met halves nothing outright. The reason names each clause with the gait's value.

The thresholds are dimensionless (descriptors are normalised by leg length, weight and the pendulum
time), set from the study's compass gaits and its paragraph saying why each gait got its label:

- drag: slow movement, minimal lift of the swing leg;
- lope: a relatively bigger step, a long stride with a large swing;
- saunter: the swing leg moves past the landing point and comes back, leisurely;
- shuffle: small steps, minimal lift;
- skim: light, fast, low, gliding;
- stagger: slow, several swings of the swing leg before the step.

Users add their own: ``register(Label("amble", ...), Rule((Clause(...), ...)))`` or any callable
``features → Score``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from gaitopt.styles.catalogue import CATALOGUE, Label
from gaitopt.styles.catalogue import label as catalogue_label

#: A gait whose best score for a label is below this does not fit it well.
GOOD_FIT = 0.5


@dataclass(frozen=True)
class Score:
    """How well a label fits a gait, and why."""

    label: str
    score: float
    reason: str


@dataclass(frozen=True)
class Clause:
    """One condition: a linear ramp over ``feature`` from ``zero`` (score 0) to ``one`` (score 1)."""

    feature: str
    zero: float
    one: float
    words: str

    def __post_init__(self) -> None:
        if self.zero == self.one:
            raise ValueError(f"clause {self.words!r}: zero and one must differ")

    def score(self, features: Mapping[str, float]) -> float:
        if self.feature not in features:
            raise ValueError(
                f"a rule needs the descriptor {self.feature!r}, which these features lack "
                f"(they have: {', '.join(sorted(features))})"
            )
        value = float(features[self.feature])
        if math.isnan(value):
            return 0.0
        return min(1.0, max(0.0, (value - self.zero) / (self.one - self.zero)))

    def explain(self, features: Mapping[str, float], score: float) -> str:
        value = float(features[self.feature])
        verdict = "yes" if score >= 0.75 else ("partly" if score > 0.25 else "no")
        return f"{self.words}: {verdict} ({self.feature} {value:.3g})"


@dataclass(frozen=True)
class Rule:
    """A conjunction of clauses, scored by their geometric mean (see the module docstring)."""

    clauses: tuple[Clause, ...]

    def __call__(self, features: Mapping[str, float], name: str = "") -> Score:
        scores = [c.score(features) for c in self.clauses]
        total = math.prod(scores) ** (1.0 / len(scores)) if scores else 0.0
        reason = "; ".join(
            c.explain(features, s) for c, s in zip(self.clauses, scores, strict=True)
        )
        return Score(name, float(total), reason)

    @property
    def features(self) -> tuple[str, ...]:
        return tuple(c.feature for c in self.clauses)


RuleFn = Callable[[Mapping[str, float]], Score]

_SLOW = Clause("tempo", 1.0, 2.0, "slow")
_LOW_LIFT = Clause("lift", 0.15, 0.03, "minimal lift")

#: The label rules, by label name (the six study labels, plus any :func:`register`-ed).
RULES: dict[str, Rule | RuleFn] = {
    "drag": Rule((_SLOW, _LOW_LIFT)),
    "lope": Rule(
        (
            Clause("step_ratio", 0.5, 0.75, "long stride"),
            Clause("swing_range", 1.0, 1.6, "large swing"),
        )
    ),
    "saunter": Rule(
        (
            Clause("excursion", 0.0, 0.05, "swings past the landing point and back"),
            Clause("tempo", 0.8, 1.5, "leisurely"),
        )
    ),
    "shuffle": Rule((Clause("step_ratio", 0.45, 0.25, "small step"), _LOW_LIFT)),
    "skim": Rule(
        (
            Clause("strength", 1.5, 0.7, "light"),
            Clause("tempo", 1.0, 0.7, "fast"),
            Clause("lift", 0.2, 0.05, "low"),
            Clause("smoothness", -12.0, -7.0, "gliding"),
        )
    ),
    "stagger": Rule((_SLOW, Clause("swing_reversals", 1.0, 3.0, "several swings"))),
}
#: Labels with rules: the catalogue's, plus any registered.
LABELS: dict[str, Label] = dict(CATALOGUE)


def register(new: Label, rule: Rule | RuleFn, *, replace: bool = False) -> None:
    """Add a label and its rule (``replace`` to change an existing one's rule)."""
    name = new.name.strip().lower()
    if name in RULES and not replace:
        raise ValueError(f"a style label {name!r} exists already (pass replace=True to change it)")
    LABELS[name] = new
    RULES[name] = rule


def label(name: str) -> Label:
    """A label with a rule by name (case-insensitive); the catalogue's error for unknown names."""
    key = str(name).strip().lower()
    if key in LABELS:
        return LABELS[key]
    try:
        return catalogue_label(key)
    except ValueError:
        raise ValueError(
            f"unknown style label {name!r}; choose one of {', '.join(LABELS)}"
        ) from None


def score(name: str, features: Mapping[str, float]) -> Score:
    """How well label ``name`` fits a gait with these features."""
    key = label(name).name.strip().lower()
    rule = RULES[key]
    result = rule(features, key) if isinstance(rule, Rule) else rule(features)
    return Score(key, float(result.score), result.reason)


def scores(features: Mapping[str, float]) -> dict[str, Score]:
    """Every label's score for these features."""
    return {name: score(name, features) for name in RULES}


def best(features: Mapping[str, float]) -> Score:
    """The best-fitting label (ties: catalogue order)."""
    return max(scores(features).values(), key=lambda s: s.score)
