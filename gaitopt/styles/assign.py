"""One verified gait per requested label: ``gaitopt palette --labels drag,lope,...``.

Why an assignment and not a ranking per label: the best drag and the best shuffle may be one gait,
and a viewer study needs a gait of its own for every label. A gait is *eligible* for a label when
that label is its own (:func:`gaitopt.styles.rules.fit`): it scores at least
:data:`~gaitopt.styles.rules.GOOD_FIT` and beats the gait's next-best label by at least
``min_margin`` (default :data:`~gaitopt.styles.rules.MARGIN`). Among eligible pairs the choice
is fit first, then distinctness:

1. the Hungarian assignment (``scipy.optimize.linear_sum_assignment``) of distinct gaits to
   labels maximising Σ_labels (score + margin), each term rounded to :data:`FIT_STEP` (gaits whose
   fits differ by less count as fitting alike) — exact: no assignment fits better;
2. among assignments that fit as well, single replacements (one label's gait for another eligible,
   unused gait of the same rounded fit) while one raises the chosen gaits' smallest pairwise
   distance (the palette's, :func:`gaitopt.styles.palette.combined_distance`): a local optimum,
   so the six gaits look as different as the fit allows.

A label without an eligible gait is *missing*, with the reason — never a gait named with a
score of 0.
"""

from __future__ import annotations

import numpy as np

from gaitopt.styles import rules
from gaitopt.styles.palette import Palette, distances, min_distance
from gaitopt.styles.ranking import StyleError, features, verified_entries

#: The Hungarian step's cost for an ineligible (gait, label) pair: never chosen over an eligible.
INELIGIBLE = 1e6
#: Fits (score + margin) are compared in steps of this: closer fits are alike.
FIT_STEP = 0.05


def parse_labels(labels: str | list[str]) -> list[str]:
    """``"drag,lope"`` or a list → label names, each known and given once (else StyleError)."""
    items = labels.split(",") if isinstance(labels, str) else list(labels)
    names = [rules.label(item).name for item in (i.strip() for i in items) if item]
    if not names:
        raise StyleError(f"--labels names no label; choose from {', '.join(rules.RULES)}")
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise StyleError(f"label {name!r} given twice in --labels; give each label once")
        seen.add(name)
    return names


def assign(library, labels: str | list[str], min_margin: float = rules.MARGIN) -> Palette:
    """The palette of one distinct verified gait per label (see the module docstring)."""
    names = parse_labels(labels)
    entries = verified_entries(library)
    if len(names) > len(entries):
        raise StyleError(
            f"--labels asks for {len(names)} labels but {library.path} has only {len(entries)} "
            "verified gaits; ask for fewer labels or sweep more gaits"
        )
    robots: dict = {}
    rows = [features(e, robots) for e in entries]
    fits = [rules.fit(r) for r in rows]
    value, eligible = _values(fits, names, min_margin)
    pairs = _hungarian(value, eligible)
    candidates = sorted({g for g in range(len(entries)) if eligible[g].any()})
    d = _candidate_distances(entries, rows, robots, candidates)
    pairs = _improve(pairs, value, eligible, d)
    chosen = [pairs[j] for j in range(len(names)) if j in pairs]
    labelled = [names[j] for j in range(len(names)) if j in pairs]
    missing = {
        name: _why_missing(name, fits, entries, min_margin)
        for j, name in enumerate(names)
        if j not in pairs
    }
    return Palette(
        entries=[entries[g] for g in chosen],
        fits=[fits[g] for g in chosen],
        names=labelled,
        min_pairwise_distance=min_distance(d, chosen) if len(chosen) > 1 else 0.0,
        distances=d[np.ix_(chosen, chosen)] if chosen else np.zeros((0, 0)),
        missing=missing,
    )


def _values(
    fits: list[rules.Fit], names: list[str], min_margin: float
) -> tuple[np.ndarray, np.ndarray]:
    """score + margin per (gait, label) in :data:`FIT_STEP` steps, and which pairs are eligible."""
    score = np.array([[f.scores[n].score for n in names] for f in fits])
    margin = np.array([[rules.margin(f.scores, n) for n in names] for f in fits])
    value = np.round((score + margin) / FIT_STEP) * FIT_STEP
    return value, (score >= rules.GOOD_FIT) & (margin >= min_margin)


def _hungarian(value: np.ndarray, eligible: np.ndarray) -> dict[int, int]:
    """label index → gait index maximising Σ value over eligible pairs, distinct gaits."""
    from scipy.optimize import linear_sum_assignment

    cost = np.where(eligible, -value, INELIGIBLE)
    rows, cols = linear_sum_assignment(cost)
    return {int(j): int(g) for g, j in zip(rows, cols, strict=True) if eligible[g, j]}


def _candidate_distances(entries, rows, robots, candidates: list[int]) -> np.ndarray:
    """The palette distance between eligible gaits (others: 0, never used), over the median."""
    n = len(entries)
    d = np.zeros((n, n))
    if len(candidates) > 1:
        sub = distances([entries[g] for g in candidates], [rows[g] for g in candidates], robots)
        off = sub[~np.eye(len(sub), dtype=bool)]
        scale = np.median(off) if np.median(off) > 0 else 1.0
        d[np.ix_(candidates, candidates)] = sub / scale
    return d


def objective(pairs: dict[int, int], value: np.ndarray, d: np.ndarray) -> tuple[float, float]:
    """(Σ rounded fit, smallest pairwise distance) of an assignment: compared fit first."""
    chosen = list(pairs.values())
    fit = round(float(sum(value[g, j] for j, g in pairs.items())) / FIT_STEP)
    return fit * FIT_STEP, min_distance(d, chosen) if len(chosen) > 1 else 0.0


def replacements(pairs: dict[int, int], eligible: np.ndarray):
    """Every assignment one replacement away: one label's gait for an unused eligible gait."""
    used = set(pairs.values())
    for j in sorted(pairs):
        for g in map(int, np.flatnonzero(eligible[:, j])):
            if g not in used:
                yield {**pairs, j: g}


def _improve(
    pairs: dict[int, int], value: np.ndarray, eligible: np.ndarray, d: np.ndarray
) -> dict[int, int]:
    """Single replacements while one raises :func:`objective` (so this ends)."""
    best = objective(pairs, value, d)
    improved = True
    while improved:
        improved = False
        for trial in replacements(pairs, eligible):
            if (v := objective(trial, value, d)) > best:
                pairs, best, improved = trial, v, True
                break
    return pairs


def _why_missing(name: str, fits: list[rules.Fit], entries: list, min_margin: float) -> str:
    """Why no verified gait got label ``name``: its best-scoring gait, and what that gait lacks."""
    i = max(range(len(fits)), key=lambda g: (fits[g].scores[name].score, -entries[g].id))
    f, s = fits[i], fits[i].scores[name]
    if s.score < rules.GOOD_FIT:
        return (
            f"no verified gait fits {name} (best: gait {entries[i].id}, {s.score:.2f} < "
            f"{rules.GOOD_FIT}: {s.reason})"
        )
    m = rules.margin(f.scores, name)
    if m < min_margin:
        rival = max((x for x in f.scores.values() if x.label != name), key=lambda x: x.score)
        return (
            f"no verified gait has {name} as its own label (best: gait {entries[i].id}, "
            f"{name} {s.score:.2f} but {rival.label} {rival.score:.2f}: margin {m:.2f} < "
            f"{min_margin})"
        )
    return f"every gait {name} fits is given another label (best: gait {entries[i].id})"
