"""A library's verified gaits, ranked per style label.

Why verified only: the descriptors of an unverified gait describe its collocation mesh (a coarse
mesh's chattering swing leg "reverses" dozens of times), not a motion of the robot. A library made
before descriptors existed has empty descriptor columns; they are computed here from the stored
trajectories (not written back: reading a library never changes it).
"""

from __future__ import annotations

import math
import os
from typing import Any

from gaitopt.styles import rules
from gaitopt.styles.descriptors import (
    DESCRIPTORS,
    STYLE_METRICS,
    UNDEFINED_OK,
    DescriptorError,
)


class StyleError(ValueError):
    """A style request a library cannot answer; the message says what to do."""


def open_library(path: str | os.PathLike):
    """The library at ``path``, read-only (a clear error for a missing or foreign file)."""
    from gaitopt.library.store import Library

    return Library(path, readonly=True)


def verified_entries(library) -> list:
    """The library's verified gaits; :class:`StyleError` if it has none."""
    entries = library.query(success=True, verified=True)
    if not entries:
        raise StyleError(
            f"no verified gaits in {library.path}: re-run the sweep (refinement is on by default)"
        )
    return entries


def features(entry, robots: dict | None = None) -> dict[str, float]:
    """The descriptors and style metrics of a library entry (computed if the library lacks them)."""
    out = {name: entry.metrics.get(name, math.nan) for name in STYLE_METRICS}
    stored = entry.descriptors
    needed = [n for n in DESCRIPTORS if n not in UNDEFINED_OK]
    if stored and not any(math.isnan(stored.get(n, math.nan)) for n in needed):
        return {**out, **{n: stored.get(n, math.nan) for n in DESCRIPTORS}}
    from gaitopt.styles.descriptors import gait_descriptors

    return {**out, **gait_descriptors(entry.gait(), entry_robot(entry, robots))}


def entry_robot(entry, robots: dict | None = None):
    """The robot of an entry (cached in ``robots``); a clear error if it cannot be loaded."""
    from gaitopt.model.robot import RobotError
    from gaitopt.results.gait_robot import gait_robot

    robots = {} if robots is None else robots
    key = (entry.spec.robot, tuple(sorted(entry.spec.robot_parameters.items())))
    if key not in robots:
        try:
            robots[key] = gait_robot(entry.gait(), where=f"gait {entry.id}")
        except RobotError as exc:
            raise DescriptorError(
                f"gait {entry.id} is of robot {entry.spec.robot!r}, which cannot be loaded "
                f"here: {exc}"
            ) from None
    return robots[key]


def gait_features(gait, robot) -> dict[str, float]:
    """Descriptors and style metrics of a gait in memory (e.g. a fresh solve)."""
    from gaitopt.results.metrics import gait_metrics
    from gaitopt.styles.descriptors import gait_descriptors

    m = gait_metrics(gait, robot)
    return {**{n: m[n] for n in STYLE_METRICS}, **gait_descriptors(gait, robot)}


def style_scores(gait, robot) -> dict[str, float]:
    """Every label's score for a gait in memory: ``{label: score}``. Only a verified gait has
    style scores (an unverified one describes its mesh): :class:`StyleError` otherwise."""
    return {name: s.score for name, s in gait_fit(gait, robot).scores.items()}


def gait_fit(gait, robot) -> rules.Fit:
    """A verified gait's :class:`~gaitopt.styles.rules.Fit` (label, margin, reason, scores);
    :class:`StyleError` for a gait not verified at a tolerance."""
    if not getattr(gait, "verified", False):
        raise StyleError(
            "style scores are only given to verified gaits; this one is not verified "
            "(refine it: solve without --no-refine)"
        )
    return rules.fit(gait_features(gait, robot))


def rank(library, labels: list[str] | None = None, top: int | None = None) -> dict[str, list]:
    """Per label, the verified gaits by score (best first): ``{label: [{"id", "score", "margin",
    "own", "reason", "step_length", "cost"}, ...]}`` — ``margin`` is the label's score minus the
    gait's best other label's, ``own`` the gait's own label, ``"tie"`` or ``"none"``
    (:attr:`Fit.verdict`); ``top`` keeps the best few."""
    names = [rules.label(n).name for n in labels] if labels else list(rules.RULES)
    entries = verified_entries(library)
    robots: dict = {}
    fits = [(e, rules.fit(features(e, robots))) for e in entries]
    out: dict[str, list[dict[str, Any]]] = {}
    for name in names:
        rows = []
        for e, f in fits:
            s = f.scores[name]
            rows.append(
                {
                    "id": e.id,
                    "score": s.score,
                    "margin": rules.margin(f.scores, name),
                    "own": f.verdict,
                    "reason": s.reason,
                    "step_length": e.spec.step_length,
                    "cost": e.spec.cost_name,
                }
            )
        rows.sort(key=lambda r: (-r["score"], -r["margin"], r["id"]))
        out[name] = rows[:top] if top else rows
    return out
