"""``gaitopt study analyze``: per-label statistics of a rating study, its bar chart and comments.

What the study reports (its "Validation" figure): the mean rating per label with one standard
deviation as error bars, and whether every label is above the middle rating 4. To that this adds
what a reader needs to judge it: n, a 95% confidence interval of the mean (Student t), a two-sided
one-sample t-test and a Wilcoxon signed-rank test of the ratings against 4 (``scipy.stats``; the
Wilcoxon test drops ratings equal to 4, its default), and how many participants were excluded and
why. Only valid ratings (``valid`` = 1) enter the statistics.

Input: the interchange CSV (``participant,gait,label,rating,explanation,valid``), or a study
directory (then the reasons for each exclusion come from its answer store).
"""

from __future__ import annotations

import math
import os
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .responses import Rating, read_csv

MIDLINE = 4.0


@dataclass
class LabelStats:
    """Statistics of one label's valid ratings (NaN where n is too small for them)."""

    n: int
    mean: float
    sd: float
    ci95: tuple[float, float]
    t: float
    p_t: float
    w: float
    p_w: float

    def to_json(self) -> dict[str, Any]:
        def f(x: float) -> float | None:
            return None if x is None or not math.isfinite(x) else float(x)

        return {
            "n": self.n,
            "mean": f(self.mean),
            "sd": f(self.sd),
            "ci95": [f(self.ci95[0]), f(self.ci95[1])],
            "t": f(self.t),
            "p_t": f(self.p_t),
            "w": f(self.w),
            "p_w": f(self.p_w),
        }


@dataclass
class Analysis:
    """A study's result: per-label statistics, the participants counted, and the excluded ones."""

    labels: dict[str, LabelStats]
    n_participants: int
    excluded: dict[str, list[str]]
    explanations: dict[str, list[tuple[int, str]]] = field(default_factory=dict)

    @property
    def n_excluded(self) -> int:
        return len(self.excluded)

    def to_json(self) -> dict[str, Any]:
        return {
            "labels": {name: s.to_json() for name, s in self.labels.items()},
            "n_participants": self.n_participants,
            "n_excluded": self.n_excluded,
        }

    def all_above_midline(self) -> bool:
        """The study's criterion: every label's mean rating above 4."""
        return all(s.mean > MIDLINE for s in self.labels.values())


def label_stats(ratings: list[int] | np.ndarray) -> LabelStats:
    """n, mean, SD (n-1), 95% CI, t-test and Wilcoxon signed-rank test against 4."""
    from scipy import stats  # here: the CLI imports this package just to register commands

    x = np.asarray(ratings, dtype=float)
    n = len(x)
    nan = math.nan
    mean = float(x.mean()) if n else nan
    sd = float(x.std(ddof=1)) if n > 1 else nan
    if n > 1 and sd > 0:
        lo, hi = stats.t.interval(0.95, n - 1, loc=mean, scale=sd / math.sqrt(n))
        t, p_t = stats.ttest_1samp(x, MIDLINE)
    else:
        lo = hi = mean if n > 1 else nan
        t = p_t = nan
    if np.any(x != MIDLINE):
        w, p_w = stats.wilcoxon(x - MIDLINE)
    else:
        w = p_w = nan
    return LabelStats(
        n, mean, sd, (float(lo), float(hi)), float(t), float(p_t), float(w), float(p_w)
    )


def analyze_ratings(rows: list[Rating], reasons: dict[str, list[str]] | None = None) -> Analysis:
    """Statistics of the valid rows; ``reasons`` (participant → why excluded) where known.

    Only participants with at least one rating count (included or excluded), so a study directory
    and the CSV written from it give the same numbers: someone who left before their first rating
    gave no response to exclude.
    """
    by_label: dict[str, list[int]] = defaultdict(list)
    explanations: dict[str, list[tuple[int, str]]] = defaultdict(list)
    valid_participants, invalid = set(), set()
    for row in rows:
        if row.valid:
            by_label[row.label].append(row.rating)
            explanations[row.label].append((row.rating, row.explanation))
            valid_participants.add(row.participant)
        else:
            invalid.add(row.participant)
    excluded = {
        p: (reasons or {}).get(p) or ["marked invalid (valid = 0)"]
        for p in sorted(invalid - valid_participants)
    }
    return Analysis(
        {name: label_stats(r) for name, r in sorted(by_label.items())},
        len(valid_participants),
        excluded,
        {name: sorted(e, key=lambda pair: pair[0]) for name, e in sorted(explanations.items())},
    )


def load_responses(path: str | os.PathLike) -> tuple[list[Rating], dict[str, list[str]] | None]:
    """The rows of an interchange CSV, or of a study directory's answer store with its reasons."""
    path = Path(path)
    if path.is_dir():
        from .config import load_config
        from .create import RESPONSES_NAME
        from .responses import ResponseStore, store_ratings

        config = load_config(path)
        if not (path / RESPONSES_NAME).is_file():
            raise FileNotFoundError(f"{path} has no answers yet ({RESPONSES_NAME})")
        with ResponseStore(path / RESPONSES_NAME) as store:
            return store_ratings(store, config)
    return read_csv(path), None


def chart(analysis: Analysis):
    """The study's figure (a matplotlib Figure): mean ± 1 SD per label, the midline at 4."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = list(analysis.labels)
    means = [analysis.labels[n].mean for n in names]
    sds = [np.nan_to_num(analysis.labels[n].sd) for n in names]
    fig = Figure(figsize=(1.0 + 0.9 * max(len(names), 2), 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.bar(names, means, yerr=sds, capsize=4, color="#6b8fb3", gid="bars")
    ax.axhline(MIDLINE, color="k", linestyle="--", linewidth=1.0, gid="midline")
    ax.set_ylim(0, 7.5)
    ax.set_yticks(range(1, 8))
    ax.set_ylabel("rating (1 least, 7 most accurate)")
    ax.set_title(f"mean ± SD, n = {analysis.n_participants} participants", fontsize=10)
    return fig


def bar_chart(analysis: Analysis, path: str | os.PathLike) -> Path:
    """Write :func:`chart` to ``path`` (PNG or SVG)."""
    path = Path(path)
    chart(analysis).savefig(path, dpi=150)
    return path


def report(analysis: Analysis) -> str:
    """The analysis as text: the table, the exclusions, the criterion, and the comments per label."""
    lines = [
        f"{analysis.n_participants} participants counted, {analysis.n_excluded} excluded",
        f"{'label':<10} {'n':>4} {'mean':>6} {'sd':>6} {'95% CI':>15} {'t':>7} {'p_t':>8} "
        f"{'W':>7} {'p_W':>8}",
    ]
    for name, s in analysis.labels.items():
        ci = f"[{s.ci95[0]:.2f}, {s.ci95[1]:.2f}]"
        lines.append(
            f"{name:<10} {s.n:>4} {s.mean:>6.2f} {s.sd:>6.2f} {ci:>15} {s.t:>7.2f} "
            f"{s.p_t:>8.2g} {s.w:>7.1f} {s.p_w:>8.2g}"
        )
    verdict = "yes" if analysis.all_above_midline() else "no"
    lines.append(f"every label's mean above {MIDLINE:g}: {verdict}")
    if analysis.excluded:
        counts = Counter(r.split(" (")[0] for why in analysis.excluded.values() for r in why)
        lines.append("excluded: " + "; ".join(f"{r}: {n}" for r, n in counts.most_common()))
        for p, why in analysis.excluded.items():
            lines.append(f"  {p}: {'; '.join(why)}")
    for name, comments in analysis.explanations.items():
        lines.append(f"\n{name}:")
        lines += [f"  [{r}] {text}" for r, text in comments]
    return "\n".join(lines)
