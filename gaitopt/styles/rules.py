"""Label rules: a gait's descriptors → how well a walking verb fits it, 0–1, with a short reason.

A rule is a conjunction of clauses, each a linear ramp over one descriptor (or a style metric,
see :data:`gaitopt.styles.descriptors.STYLE_METRICS`): a "high" clause scores 0 at or below ``zero``
and 1 at or above ``one``; a "low" clause is the same ramp with ``one < zero``. The rule's score is
the geometric mean of its clauses' scores, so a gait fits a label only if it fits every clause,
and a clause half met halves nothing outright. The reason names each clause with the gait's value.
An ``optional`` clause whose descriptor is undefined (NaN: a planar robot's side sway) is left
out instead of failing the rule.

Each rule says the study's reason for its label (the paragraph after its Table "train_words"),
plus the *contrast* clauses that tell it from the label whose reason it shares: drag and shuffle
share a minimal lift (drag is slow, shuffle is not), drag and stagger are both slow (drag swings
once, stagger several times), saunter and stagger are both unhurried (saunter swings once, past
the landing point and back), shuffle and skim are both quick and low (a shuffle's feet never
leave the ground, a skim's clear it). A gait's label is the top score only if it wins by
:data:`MARGIN` (:func:`fit`); a tie is reported as one, never broken by catalogue order.

The thresholds are dimensionless: lengths in leg lengths ℓ, times in the pendulum time
T_p = 2 sqrt(ℓ / g) (0.64 s for a 1 m leg) — see ``docs/styles.md`` for each one in those units:

- drag: slow, a minimal lift, one steady swing;
- lope: a long stride, not slow (bounding);
- saunter: leisurely, the swing foot passing the landing point and coming back, in one swing;
- shuffle: small steps, a minimal lift, not slow;
- skim: quick, low but clear of the ground, gliding (smooth);
- stagger: slow, several swings of the swing leg before the step (a 3D robot: swaying sideways).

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
#: A gait's label must beat its next-best label by this much; closer is a tie (no label).
MARGIN = 0.1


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
    #: Left out of its rule when the descriptor is NaN (undefined for this robot).
    optional: bool = False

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
        clauses = [c for c in self.clauses if not (c.optional and _undefined(features, c))]
        scores = [c.score(features) for c in clauses]
        total = math.prod(scores) ** (1.0 / len(scores)) if scores else 0.0
        reason = "; ".join(c.explain(features, s) for c, s in zip(clauses, scores, strict=True))
        return Score(name, float(total), reason)

    @property
    def features(self) -> tuple[str, ...]:
        return tuple(c.feature for c in self.clauses)


def _undefined(features: Mapping[str, float], clause: Clause) -> bool:
    value = features.get(clause.feature, math.nan)
    return value is None or math.isnan(float(value))


RuleFn = Callable[[Mapping[str, float]], Score]

# Clauses (thresholds: ``docs/styles.md``). tempo = T / T_p; lift = swing-foot peak height / ℓ;
# step_ratio = step length / ℓ; excursion = how far the foot passes its landing point / ℓ;
# swings = forward strokes of the swing foot; smoothness = log dimensionless jerk of the swing.
_SLOW = Clause("tempo", 1.5, 2.5, "slow")
_NOT_SLOW = Clause("tempo", 2.5, 1.5, "not slow")
_MINIMAL_LIFT = Clause("lift", 0.1, 0.03, "minimal lift")
_ONE_SWING = Clause("swings", 3.0, 1.0, "one steady swing")

#: The label rules, by label name (the six study labels, plus any :func:`register`-ed).
RULES: dict[str, Rule | RuleFn] = {
    "drag": Rule((_SLOW, _MINIMAL_LIFT, _ONE_SWING)),
    "lope": Rule((Clause("step_ratio", 0.5, 0.7, "long stride"), _NOT_SLOW)),
    "saunter": Rule(
        (
            Clause("tempo", 1.2, 2.0, "leisurely"),
            Clause("excursion", 0.02, 0.1, "passes the landing point and comes back"),
            Clause("swings", 3.0, 2.0, "in one swing"),
        )
    ),
    "shuffle": Rule((Clause("step_ratio", 0.35, 0.2, "small steps"), _MINIMAL_LIFT, _NOT_SLOW)),
    "skim": Rule(
        (
            Clause("tempo", 1.0, 0.7, "quick"),
            Clause("lift", 0.2, 0.12, "low"),
            Clause("lift", 0.03, 0.06, "clear of the ground"),
            Clause("smoothness", -12.0, -8.0, "gliding"),
        )
    ),
    "stagger": Rule(
        (
            _SLOW,
            Clause("swings", 1.0, 3.0, "several swings"),
            Clause("sway", 0.04, 0.1, "sways side to side", optional=True),
        )
    ),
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
    """The top-scoring label's score (equal scores: catalogue order). Whether it is the gait's
    label, or a tie, is :func:`fit`'s answer: use that to name a gait."""
    return max(scores(features).values(), key=lambda s: s.score)


@dataclass(frozen=True)
class Fit:
    """Which label a gait has, by how much, and why (see :func:`fit`).

    ``label`` is the gait's label, or None when no label fits well (``best.score`` below
    :data:`GOOD_FIT`) or the top two are within :data:`MARGIN` of each other (a tie);
    ``margin`` is the top score minus the next-best label's."""

    label: str | None
    best: Score
    runner_up: Score | None
    margin: float
    scores: dict[str, Score]

    @property
    def tie(self) -> bool:
        """The top labels fit alike (within :data:`MARGIN`): no single label."""
        return self.best.score >= GOOD_FIT and self.margin < MARGIN

    @property
    def verdict(self) -> str:
        """``"drag"``, ``"tie"`` or ``"none"``: what a table or map calls the gait."""
        return self.label or ("tie" if self.tie else "none")

    def describe(self) -> str:
        """One line: the label with its score and margin, a tie with both labels, or none."""
        b, r = self.best, self.runner_up
        other = f"{r.label} {r.score:.2f}" if r else "no other label"
        if self.label:
            return f"{b.label} {b.score:.2f}, margin {self.margin:.2f} over {other}"
        if self.tie:
            return f"tie: {b.label} {b.score:.2f} and {other} (margin {self.margin:.2f} < {MARGIN})"
        return f"no label fits well (best {b.label} {b.score:.2f} < {GOOD_FIT})"

    def to_json(self) -> dict[str, object]:
        return {
            "label": self.label,
            "verdict": self.verdict,
            "best": self.best.label,
            "score": self.best.score,
            "margin": self.margin,
            "runner_up": self.runner_up.label if self.runner_up else None,
            "reason": self.best.reason,
            "scores": {k: s.score for k, s in self.scores.items()},
        }


def margin(all_scores: Mapping[str, Score], name: str) -> float:
    """Label ``name``'s score minus the best other label's (negative: another fits better)."""
    others = [s.score for k, s in all_scores.items() if k != name]
    return all_scores[name].score - (max(others) if others else 0.0)


def fit(features: Mapping[str, float]) -> Fit:
    """The gait's label, its margin over the next-best label, and its reason: every label is
    scored, and the top one is the gait's label only if it fits (score >= :data:`GOOD_FIT`)
    and wins by at least :data:`MARGIN`. Equal top scores are a tie, never broken by order."""
    all_scores = scores(features)
    ranked = sorted(all_scores.values(), key=lambda s: -s.score)
    top, runner = ranked[0], (ranked[1] if len(ranked) > 1 else None)
    gap = top.score - (runner.score if runner else 0.0)
    has = top.score >= GOOD_FIT and gap >= MARGIN
    return Fit(top.label if has else None, top, runner, float(gap), all_scores)
