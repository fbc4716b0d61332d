"""``gaitopt study analyze``: what a viewer study shows, per design, with its charts and comments.

What the study reports (its "Validation" figure): the mean rating per label with one standard
deviation as error bars, and whether every label is above the middle rating 4. To that this adds
what a reader needs to judge it, per design (:mod:`gaitopt.study.stats` says why each test):

- ``rating``: per label n, mean, SD, 95 % CI, a t-test with Cohen's d and a Wilcoxon signed-rank
  test (ratings of 4 kept: zsplit) with the rank-biserial correlation, against 4, Holm-corrected
  over the labels;
- ``all-labels``: the matrix of mean ratings (gait x label), each gait's own label against 4 as
  above, and each gait's own-label advantage (a viewer's rating of the gait's own label minus
  their mean rating of the other labels for that gait) tested against 0 the same way;
- ``forced-choice``: the confusion matrix, accuracy against chance (binomial test; and per viewer),
  Cohen's and Fleiss' kappa, and per label the recall against chance (Holm over the labels);
- always: how many participants were counted and excluded, and why. From a study directory that
  is every participant the store knows, so the count equals ``participants.csv``'s invalid rows;
  a CSV holds only participants who answered a gait's page.

Only valid rows (``valid`` = 1) enter the statistics.

Input: the interchange CSV, or a study directory (then the reasons for each exclusion come from
its answer store).
"""

from __future__ import annotations

import os
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .charts import bar_chart, chart
from .responses import Rating, read_csv
from .stats import ALTERNATIVE, ZERO_METHOD, ChoiceStats, LabelStats, holm_columns, one_sample

MIDLINE = 4.0

__all__ = [
    "MIDLINE",
    "Analysis",
    "LabelStats",
    "analyze_ratings",
    "bar_chart",
    "chart",
    "label_stats",
    "load_responses",
    "report",
]


@dataclass
class Analysis:
    """A study's result: the design's statistics, the participants counted, the excluded ones.

    ``labels``: per label, its valid ratings against 4 (rating: the label's gait; all-labels: the
    gait's own label; empty for forced-choice). ``matrix``: all-labels' mean rating per gait label
    and label rated. ``advantage``: all-labels' own-label advantage per gait label, against 0.
    ``choice``: forced-choice's statistics. ``n_started``: participants the store (or imported
    export) knows, None for a bare CSV.
    """

    labels: dict[str, LabelStats]
    n_participants: int
    excluded: dict[str, list[str]]
    explanations: dict[str, list[tuple[Any, str]]] = field(default_factory=dict)
    design: str = "rating"
    matrix: dict[str, dict[str, float]] = field(default_factory=dict)
    advantage: dict[str, LabelStats] = field(default_factory=dict)
    choice: ChoiceStats | None = None
    n_started: int | None = None

    @property
    def n_excluded(self) -> int:
        return len(self.excluded)

    @property
    def empty(self) -> bool:
        """No valid answer to analyse."""
        return self.n_participants == 0

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "design": self.design,
            "labels": {name: s.to_json() for name, s in self.labels.items()},
            "n_participants": self.n_participants,
            "n_excluded": self.n_excluded,
            "n_started": self.n_started,
            "excluded": self.excluded,
            "tests": {"alternative": ALTERNATIVE, "wilcoxon_zero_method": ZERO_METHOD,
                      "correction": "holm"},
        }  # fmt: skip
        if self.design == "all-labels":
            out["matrix"] = {
                g: {k: _num(v) for k, v in row.items()} for g, row in self.matrix.items()
            }
            out["advantage"] = {name: s.to_json() for name, s in self.advantage.items()}
        if self.choice is not None:
            out["choice"] = self.choice.to_json()
        return out

    def all_above_midline(self) -> bool:
        """The study's criterion: every label's mean rating above 4."""
        return bool(self.labels) and all(s.mean > MIDLINE for s in self.labels.values())


def _num(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


def label_stats(ratings: list[int] | np.ndarray) -> LabelStats:
    """Ratings against the middle rating 4 (see :func:`gaitopt.study.stats.one_sample`)."""
    return one_sample(ratings, MIDLINE)


def analyze_ratings(rows: list[Rating], reasons: dict[str, list[str]] | None = None) -> Analysis:
    """The statistics of the valid rows, by the rows' design; ``reasons`` (every participant of a
    study's store or an imported export → why excluded, empty when valid) where known.

    With ``reasons`` every participant it names counts, counted or excluded, including those who
    left before their first gait page; without, only those with a row.
    """
    kind = rows[0].design if rows else "rating"
    valid = [r for r in rows if r.valid]
    counted = {r.participant for r in valid}
    out = Analysis(
        {}, len(counted), _excluded(rows, reasons, counted), _explanations(valid), kind,
        n_started=None if reasons is None else len(reasons),
    )  # fmt: skip
    if kind == "forced-choice":
        out.choice = _choices(valid) if valid else None
    elif kind == "all-labels":
        own = [r for r in valid if r.rated == r.label]
        out.labels = _by_label(own)
        out.matrix, out.advantage = _matrix(valid), _advantage(valid)
    else:
        out.labels = _by_label(valid)
    return out


def _excluded(
    rows: list[Rating], reasons: dict[str, list[str]] | None, counted: set[str]
) -> dict[str, list[str]]:
    if reasons is not None:
        return {p: why for p, why in sorted(reasons.items()) if why}
    invalid = {r.participant for r in rows if not r.valid}
    return {p: ["marked invalid (valid = 0)"] for p in sorted(invalid - counted)}


def _by_label(rows: list[Rating]) -> dict[str, LabelStats]:
    by_label: dict[str, list[int]] = defaultdict(list)
    for row in rows:
        by_label[row.label].append(row.rating)
    return holm_columns({name: label_stats(r) for name, r in sorted(by_label.items())})


def _explanations(rows: list[Rating]) -> dict[str, list[tuple[Any, str]]]:
    """Per gait label, each page's answer (rating, or label chosen) and its explanation."""
    out: dict[str, list[tuple[Any, str]]] = defaultdict(list)
    for row in rows:
        if row.design == "forced-choice":
            out[row.label].append((row.choice, row.explanation))
        elif row.rated_label == row.label:
            out[row.label].append((row.rating, row.explanation))
    return {name: sorted(e, key=lambda pair: str(pair[0])) for name, e in sorted(out.items())}


def _frame(rows: list[Rating]):
    import pandas as pd

    return pd.DataFrame(
        [(r.participant, r.gait, r.label, r.rated_label, r.rating) for r in rows],
        columns=["participant", "gait", "label", "rated", "rating"],
    )


def _matrix(rows: list[Rating]) -> dict[str, dict[str, float]]:
    """Mean rating per gait label (rows) and label rated (columns)."""
    table = _frame(rows).pivot_table(
        index="label", columns="rated", values="rating", aggfunc="mean"
    )
    return {g: {k: float(v) for k, v in table.loc[g].items()} for g in table.index}


def _advantage(rows: list[Rating]) -> dict[str, LabelStats]:
    """Per gait label: each viewer's rating of the gait's own label minus their mean rating of the
    gait's other labels, against 0."""
    frame = _frame(rows)
    frame["own"] = frame["rated"] == frame["label"]
    pages = frame.groupby(["label", "participant", "own"])["rating"].mean().unstack("own")
    pages = pages.dropna()
    if pages.empty or True not in pages or False not in pages:
        return {}
    gain = pages[True] - pages[False]
    return holm_columns(
        {name: one_sample(gain.xs(name, level="label").to_numpy(), 0.0)
         for name in sorted(gain.index.get_level_values("label").unique())}
    )  # fmt: skip


def _choices(rows: list[Rating]) -> ChoiceStats:
    from .stats import choice_stats

    labels = sorted({r.label for r in rows})
    return choice_stats(
        labels,
        [r.label for r in rows],
        [r.choice for r in rows],
        [r.gait for r in rows],
        [r.participant for r in rows],
    )


def load_responses(
    path: str | os.PathLike, study: str | os.PathLike | None = None
) -> tuple[list[Rating], dict[str, list[str]] | None]:
    """The rows of an interchange CSV, or of a study directory's answer store with its reasons.

    ``study``: the study directory a CSV belongs to; its rows must then be of that study (design,
    gaits, labels), else a :class:`~gaitopt.study.config.StudyError` names the first row that is not.
    """
    from .config import load_config

    path = Path(path)
    if path.is_dir():
        from .create import RESPONSES_NAME
        from .responses import ResponseStore, store_ratings

        config = load_config(path)
        if not (path / RESPONSES_NAME).is_file():
            raise FileNotFoundError(f"{path} has no answers yet ({RESPONSES_NAME})")
        with ResponseStore(path / RESPONSES_NAME) as store:
            return store_ratings(store, config)
    return read_csv(path, None if study is None else load_config(study)), None


def _p(x: float) -> str:
    return "" if not np.isfinite(x) else f"{x:.2g}"


def _stats_table(table: dict[str, LabelStats], title: str) -> list[str]:
    """Per label: n, mean, SD, CI, t (p, Holm p, d), W (p, Holm p, rank-biserial), n at mu."""
    lines = [
        title,
        f"{'label':<10} {'n':>4} {'mean':>6} {'sd':>5} {'95% CI':>14} {'t':>6} {'p_t':>7} "
        f"{'holm':>7} {'d':>5} {'W':>6} {'p_W':>7} {'holm':>7} {'r_rb':>5} {'=mu':>4}",
    ]
    for name, s in table.items():
        ci = f"[{s.ci95[0]:.2f}, {s.ci95[1]:.2f}]"
        lines.append(
            f"{name:<10} {s.n:>4} {s.mean:>6.2f} {s.sd:>5.2f} {ci:>14} {s.t:>6.2f} "
            f"{_p(s.p_t):>7} {_p(s.p_t_holm):>7} {s.d:>5.2f} {s.w:>6.1f} {_p(s.p_w):>7} "
            f"{_p(s.p_w_holm):>7} {s.r_rb:>5.2f} {s.n_at_mu:>4}"
        )
    return lines


def _matrix_lines(matrix: dict[str, dict[str, float]]) -> list[str]:
    columns = sorted({k for row in matrix.values() for k in row})
    lines = ["mean rating (rows: the gait's own label; columns: the label rated)"]
    lines.append(f"{'gait':<10} " + " ".join(f"{c:>8}" for c in columns) + "  best")
    for gait, row in matrix.items():
        best = max(row, key=lambda k: row[k] if np.isfinite(row[k]) else -np.inf)
        cells = " ".join(f"{row.get(c, np.nan):>8.2f}" for c in columns)
        lines.append(f"{gait:<10} {cells}  {best}{'' if best == gait else '  (not its own)'}")
    return lines


def _choice_lines(c: ChoiceStats) -> list[str]:
    lines = ["confusion matrix (rows: the gait's own label; columns: the label chosen)"]
    lines.append(f"{'gait':<10} " + " ".join(f"{name:>8}" for name in c.labels) + "  recall")
    for name, counts in zip(c.labels, c.confusion, strict=True):
        row = c.per_label[name]
        recall = "" if not np.isfinite(row["recall"]) else f"{row['recall']:.2f}"
        lines.append(f"{name:<10} " + " ".join(f"{n:>8d}" for n in counts) + f"  {recall}")
    v = c.viewers
    lines += [
        f"accuracy {c.accuracy:.3f} ({c.correct} of {c.n}; 95% CI [{c.ci95[0]:.3f}, "
        f"{c.ci95[1]:.3f}]) against chance {c.chance:.3f}: binomial p = {_p(c.p_binom)}",
        f"per viewer (n = {v.n}): mean accuracy {v.mean:.3f}, t = {v.t:.2f}, p = {_p(v.p_t)}, "
        f"d = {v.d:.2f}; Wilcoxon W = {v.w:.1f}, p = {_p(v.p_w)}, r_rb = {v.r_rb:.2f}",
        f"Cohen's kappa (gait labels vs choices) {c.cohen_kappa:.3f}; Fleiss' kappa (among "
        f"viewers) {c.fleiss_kappa:.3f}",
        f"{'label':<10} {'n':>4} {'recall':>6} {'95% CI':>14} {'h':>5} {'p':>7} {'holm':>7} "
        f"{'precision':>9}",
    ]
    for name, row in c.per_label.items():
        ci = f"[{row['ci95_low']:.2f}, {row['ci95_high']:.2f}]"
        lines.append(
            f"{name:<10} {row['n']:>4} {row['recall']:>6.2f} {ci:>14} {row['h']:>5.2f} "
            f"{_p(row['p']):>7} {_p(row['p_holm']):>7} {row['precision']:>9.2f}"
        )
    return lines


def _count_line(analysis: Analysis) -> str:
    line = f"{analysis.n_participants} participants counted, {analysis.n_excluded} excluded"
    if analysis.n_started is not None:
        line += f" (of {analysis.n_started} who started)"
    return line


def report(analysis: Analysis) -> str:
    """The analysis as text: the design's tables, the exclusions, and the comments per label."""
    lines = [f"design: {analysis.design}", _count_line(analysis)]
    lines.append(
        f"tests: {ALTERNATIVE}; Wilcoxon signed-rank with zero_method={ZERO_METHOD!r} (answers "
        "equal to the reference kept, ranks split); p values Holm-corrected over the labels"
    )
    if analysis.design == "all-labels":
        lines += _matrix_lines(analysis.matrix)
    if analysis.labels:
        title = "each label's ratings" if analysis.design == "rating" else "own-label ratings"
        lines += _stats_table(analysis.labels, f"{title} against {MIDLINE:g}")
        verdict = "yes" if analysis.all_above_midline() else "no"
        lines.append(f"every label's mean above {MIDLINE:g}: {verdict}")
    if analysis.advantage:
        lines += _stats_table(
            analysis.advantage, "own-label advantage (own rating minus mean of the others), vs 0"
        )
    if analysis.choice is not None:
        lines += _choice_lines(analysis.choice)
    lines += _exclusion_lines(analysis.excluded)
    for name, comments in analysis.explanations.items():
        lines.append(f"\n{name}:")
        lines += [f"  [{answer}] {text}" for answer, text in comments]
    return "\n".join(lines)


def _exclusion_lines(excluded: dict[str, list[str]]) -> list[str]:
    if not excluded:
        return []
    from collections import Counter

    counts = Counter(r.split(" (")[0] for why in excluded.values() for r in why)
    lines = ["excluded: " + "; ".join(f"{r}: {n}" for r, n in counts.most_common())]
    lines += [f"  {p}: {'; '.join(why)}" for p, why in excluded.items()]
    return lines
