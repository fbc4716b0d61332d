"""The statistics of a viewer study, each from scipy, statsmodels or scikit-learn.

Why these tests and not others:

- **Against a reference value** (ratings against the middle rating 4, a viewer's accuracy against
  chance, a gait's own-label advantage against 0): a two-sided one-sample t-test with Cohen's d
  (the mean difference in standard deviations), and a Wilcoxon signed-rank test with the matched
  pairs rank-biserial correlation, because ratings are ordinal. The Wilcoxon test keeps answers
  equal to the reference: ``zero_method="zsplit"`` ranks them with the others and splits their
  ranks evenly between the two signs. scipy's default (``"wilcox"``) drops them, which for a 1..7
  rating silently discards every viewer who answered 4 (9 of 25 for one label in a trial study)
  and so overstates the agreement of the rest.
- **Several labels at once**: the p values of one test over the labels are Holm-corrected
  (``statsmodels.stats.multitest.multipletests``), which holds the chance of any false "this label
  is seen" at 5 % without assuming the tests independent.
- **Forced choice**: the confusion matrix (``sklearn.metrics.confusion_matrix``), accuracy against
  chance 1/L by an exact binomial test (``scipy.stats.binomtest``; it treats every choice as
  independent, so the per-viewer accuracy test beside it is the one that respects that each viewer
  made L choices), Cohen's kappa between the gaits' labels and the viewers' choices
  (``sklearn.metrics.cohen_kappa_score``), Fleiss' kappa for the agreement among viewers
  (``statsmodels.stats.inter_rater.fleiss_kappa``), and per label the recall with its binomial test,
  a Wilson interval and Cohen's h against chance (``statsmodels.stats.proportion``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

#: How the Wilcoxon signed-rank test treats answers equal to the reference (see the docstring).
ZERO_METHOD = "zsplit"
#: Every test here is two-sided.
ALTERNATIVE = "two-sided"


def _f(x: Any) -> float | None:
    """A JSON number (NaN and infinities as null)."""
    return None if x is None or not math.isfinite(x) else float(x)


@dataclass
class LabelStats:
    """One sample against a reference value ``mu`` (NaN where n is too small for a statistic).

    ``n_at_mu`` answers equal ``mu``: they are kept in the Wilcoxon test (zsplit). ``p_t_holm``
    and ``p_w_holm`` are set by :func:`holm_columns` once every label's test is known.
    """

    n: int
    mean: float
    sd: float
    ci95: tuple[float, float]
    t: float
    p_t: float
    w: float
    p_w: float
    d: float = math.nan
    r_rb: float = math.nan
    n_at_mu: int = 0
    mu: float = 4.0
    p_t_holm: float = math.nan
    p_w_holm: float = math.nan

    def to_json(self) -> dict[str, Any]:
        out = {k: _f(v) if isinstance(v, float) else v for k, v in asdict(self).items()}
        out["ci95"] = [_f(self.ci95[0]), _f(self.ci95[1])]
        return out


def rank_biserial(diff: np.ndarray) -> float:
    """The matched-pairs rank-biserial correlation of differences, zeros split as in zsplit:
    (R+ - R-) / (R+ + R-), from -1 (all below) to 1 (all above)."""
    from scipy.stats import rankdata

    diff = np.asarray(diff, dtype=float)
    if not len(diff):
        return math.nan
    ranks = rankdata(np.abs(diff))
    half_zero = 0.5 * ranks[diff == 0].sum()
    r_plus = ranks[diff > 0].sum() + half_zero
    r_minus = ranks[diff < 0].sum() + half_zero
    return float((r_plus - r_minus) / (r_plus + r_minus))


def one_sample(values: list[float] | np.ndarray, mu: float) -> LabelStats:
    """n, mean, SD (n-1), 95 % CI, t-test with Cohen's d, Wilcoxon (zsplit) with rank-biserial."""
    from scipy import stats  # here: the CLI imports this package just to register commands

    x = np.asarray(values, dtype=float)
    n, nan = len(x), math.nan
    mean = float(x.mean()) if n else nan
    sd = float(x.std(ddof=1)) if n > 1 else nan
    lo = hi = t = p_t = d = nan
    if n > 1 and sd > 0:
        lo, hi = stats.t.interval(0.95, n - 1, loc=mean, scale=sd / math.sqrt(n))
        t, p_t = stats.ttest_1samp(x, mu)
        d = (mean - mu) / sd
    elif n > 1:
        lo = hi = mean
    w = p_w = nan
    if np.any(x != mu):
        res = stats.wilcoxon(x - mu, zero_method=ZERO_METHOD, alternative=ALTERNATIVE)
        w, p_w = res.statistic, res.pvalue
    return LabelStats(
        n, mean, sd, (float(lo), float(hi)), float(t), float(p_t), float(w), float(p_w),
        float(d), rank_biserial(x - mu) if n else nan, int(np.sum(x == mu)), float(mu),
    )  # fmt: skip


def holm(pvalues: list[float]) -> list[float]:
    """Holm-corrected p values (statsmodels); NaN ones stay NaN and do not count as tests."""
    from statsmodels.stats.multitest import multipletests

    p = np.asarray(pvalues, dtype=float)
    out = np.full(len(p), math.nan)
    ok = np.isfinite(p)
    if ok.any():
        out[ok] = multipletests(p[ok], method="holm")[1]
    return [float(v) for v in out]


def holm_columns(table: dict[str, LabelStats]) -> dict[str, LabelStats]:
    """Set ``p_t_holm`` and ``p_w_holm`` over the labels of ``table`` (in place; returned)."""
    names = list(table)
    for raw, corrected in (("p_t", "p_t_holm"), ("p_w", "p_w_holm")):
        for name, p in zip(names, holm([getattr(table[n], raw) for n in names]), strict=True):
            setattr(table[name], corrected, p)
    return table


@dataclass
class ChoiceStats:
    """A forced-choice study's result (see the module docstring)."""

    labels: list[str]
    confusion: list[list[int]]  # rows: a gait's own label; columns: the label chosen
    n: int
    correct: int
    accuracy: float
    chance: float
    ci95: tuple[float, float]
    p_binom: float
    cohen_kappa: float
    fleiss_kappa: float
    per_label: dict[str, dict[str, Any]]
    viewers: LabelStats  # each viewer's accuracy against chance

    def to_json(self) -> dict[str, Any]:
        return {
            "labels": self.labels,
            "confusion": self.confusion,
            "n": self.n,
            "correct": self.correct,
            "accuracy": _f(self.accuracy),
            "chance": self.chance,
            "ci95": [_f(self.ci95[0]), _f(self.ci95[1])],
            "p_binom": _f(self.p_binom),
            "cohen_kappa": _f(self.cohen_kappa),
            "fleiss_kappa": _f(self.fleiss_kappa),
            "per_label": {
                k: {f: _f(v) if isinstance(v, float) else v for f, v in d.items()}
                for k, d in self.per_label.items()
            },
            "viewers": self.viewers.to_json(),
        }


def choice_stats(
    labels: list[str], truth: list[str], chosen: list[str], gaits: list[str], viewers: list[str]
) -> ChoiceStats:
    """The statistics of forced choices: ``truth[i]`` (the gait's own label) and ``chosen[i]`` of
    choice i, made by ``viewers[i]`` about gait ``gaits[i]``; ``labels``: the options."""
    from scipy.stats import binomtest
    from sklearn.metrics import cohen_kappa_score, confusion_matrix

    chance = 1.0 / len(labels)
    matrix = confusion_matrix(truth, chosen, labels=labels)
    correct = int(np.trace(matrix))
    n = int(matrix.sum())
    test = binomtest(correct, n, chance, alternative=ALTERNATIVE)
    ci = test.proportion_ci(0.95, method="wilson")
    hits: dict[str, list[float]] = {}
    for viewer, t, c in zip(viewers, truth, chosen, strict=True):
        hits.setdefault(viewer, []).append(float(t == c))
    return ChoiceStats(
        labels=list(labels),
        confusion=matrix.tolist(),
        n=n,
        correct=correct,
        accuracy=correct / n,
        chance=chance,
        ci95=(float(ci.low), float(ci.high)),
        p_binom=float(test.pvalue),
        cohen_kappa=_kappa(cohen_kappa_score, truth, chosen),
        fleiss_kappa=_fleiss(labels, gaits, chosen),
        per_label=_per_label(labels, matrix, chance),
        viewers=one_sample([np.mean(v) for v in hits.values()], chance),
    )


def _kappa(fn, *args) -> float:
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(fn(*args))


def _fleiss(labels: list[str], gaits: list[str], chosen: list[str]) -> float:
    """Fleiss' kappa with gaits as subjects; NaN unless every gait has as many choices."""
    from statsmodels.stats.inter_rater import fleiss_kappa

    names = sorted(set(gaits))
    table = np.zeros((len(names), len(labels)), dtype=int)
    for g, c in zip(gaits, chosen, strict=True):
        table[names.index(g), labels.index(c)] += 1
    sums = table.sum(axis=1)
    if len(names) < 2 or len(set(sums)) != 1 or sums[0] < 2:
        return math.nan
    return _kappa(fleiss_kappa, table)


def _per_label(labels: list[str], matrix: np.ndarray, chance: float) -> dict[str, dict]:
    """Per label: its gaits' choices, recall (binomial test against chance, Wilson 95 % CI,
    Cohen's h), precision, Holm over the labels."""
    from scipy.stats import binomtest
    from statsmodels.stats.proportion import proportion_effectsize

    out = {}
    for i, name in enumerate(labels):
        n, k, chosen = int(matrix[i].sum()), int(matrix[i, i]), int(matrix[:, i].sum())
        row: dict[str, Any] = {"n": n, "correct": k, "chosen": chosen}
        row["precision"] = k / chosen if chosen else math.nan
        if n:
            test = binomtest(k, n, chance, alternative=ALTERNATIVE)
            ci = test.proportion_ci(0.95, method="wilson")
            row |= {"recall": k / n, "ci95_low": float(ci.low), "ci95_high": float(ci.high)}
            row |= {"h": float(proportion_effectsize(k / n, chance)), "p": float(test.pvalue)}
        else:
            row |= dict.fromkeys(("recall", "ci95_low", "ci95_high", "h", "p"), math.nan)
        out[name] = row
    for name, p in zip(labels, holm([out[n]["p"] for n in labels]), strict=True):
        out[name]["p_holm"] = p
    return out
