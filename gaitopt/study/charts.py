"""The figures of a study's analysis, one per design.

Ratings are drawn on their own 1..7 axis: a bar starts at 1, the lowest answer, not at 0 (a bar
from 0 makes a mean of 2 look half as good as a mean of 4, and every label look agreeable), with
the middle rating 4 as a dashed line. Mean-rating matrices use one colour scale fixed to 1..7 so
two studies' figures compare. Forced choice is drawn as proportions (0..1) with chance marked.

The analysis is passed in (a :class:`gaitopt.study.analyze.Analysis`; not imported here: the
analysis imports this module).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

MIDLINE = 4.0
SCALE = (1, 7)
BAR = "#6b8fb3"


def _figure(panels: int, width: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, 3.8), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, [fig.add_subplot(1, panels, i + 1) for i in range(panels)]


def rating_bars(ax, table: dict, title: str) -> None:
    """Mean ± 1 SD per label, bars from 1, the y axis 1..7, the midline at 4."""
    names = list(table)
    means = np.array([table[n].mean for n in names])
    sds = [np.nan_to_num(table[n].sd) for n in names]
    low = SCALE[0]
    ax.bar(names, means - low, bottom=low, yerr=sds, capsize=4, color=BAR, gid="bars")
    ax.axhline(MIDLINE, color="k", linestyle="--", linewidth=1.0, gid="midline")
    ax.set_ylim(*SCALE)
    ax.set_yticks(range(SCALE[0], SCALE[1] + 1))
    ax.set_ylabel("rating (1 least, 7 most accurate)")
    ax.set_title(title, fontsize=10)
    ax.tick_params(axis="x", labelrotation=30)


def heatmap(ax, values: np.ndarray, rows: list[str], columns: list[str], *, vmin, vmax, text):
    """A labelled matrix; ``text[i][j]`` is written in each cell."""
    image = ax.imshow(values, cmap="viridis", vmin=vmin, vmax=vmax, aspect="auto")
    ax.set_xticks(range(len(columns)), columns, rotation=30)
    ax.set_yticks(range(len(rows)), rows)
    middle = (vmin + vmax) / 2
    for i in range(len(rows)):
        for j in range(len(columns)):
            dark = np.isfinite(values[i, j]) and values[i, j] > middle
            ax.text(j, i, text[i][j], ha="center", va="center", fontsize=8,
                    color="k" if dark else "w")  # fmt: skip
    return image


def chart(analysis):
    """The analysis' figure (a matplotlib Figure), by its design."""
    n = analysis.n_participants
    if analysis.design == "forced-choice" and analysis.choice is not None:
        return _choice_chart(analysis.choice, n)
    if analysis.design == "all-labels" and analysis.matrix:
        return _matrix_chart(analysis, n)
    fig, (ax,) = _figure(1, 1.0 + 0.9 * max(len(analysis.labels), 2))
    rating_bars(ax, analysis.labels, f"mean ± SD, n = {n} participants")
    return fig


def _matrix_chart(analysis, n: int):
    rows = list(analysis.matrix)
    columns = sorted({k for row in analysis.matrix.values() for k in row})
    values = np.array([[analysis.matrix[g].get(c, np.nan) for c in columns] for g in rows])
    fig, (left, right) = _figure(2, 3.0 + 1.5 * len(columns))
    text = [[f"{v:.1f}" if np.isfinite(v) else "" for v in row] for row in values]
    image = heatmap(left, values, rows, columns, vmin=SCALE[0], vmax=SCALE[1], text=text)
    left.set_xlabel("label rated")
    left.set_ylabel("gait (its own label)")
    left.set_title(f"mean rating, n = {n} participants", fontsize=10)
    fig.colorbar(image, ax=left, ticks=range(SCALE[0], SCALE[1] + 1), label="mean rating (1..7)")
    rating_bars(right, analysis.labels, "own label: mean ± SD")
    return fig


def _choice_chart(choice, n: int):
    counts = np.array(choice.confusion, dtype=float)
    totals = counts.sum(axis=1, keepdims=True)
    share = np.divide(counts, totals, out=np.full_like(counts, np.nan), where=totals > 0)
    fig, (left, right) = _figure(2, 3.0 + 1.5 * len(choice.labels))
    text = [[f"{int(c)}" for c in row] for row in counts]
    image = heatmap(left, share, choice.labels, choice.labels, vmin=0, vmax=1, text=text)
    left.set_xlabel("label chosen")
    left.set_ylabel("gait (its own label)")
    left.set_title(f"choices (share of each gait's), n = {n} participants", fontsize=10)
    fig.colorbar(image, ax=left, label="share of the gait's choices")
    rows = [choice.per_label[name] for name in choice.labels]
    recall = np.array([r["recall"] for r in rows])
    err = np.array([[r["recall"] - r["ci95_low"], r["ci95_high"] - r["recall"]] for r in rows]).T
    right.bar(choice.labels, recall, yerr=err, capsize=4, color=BAR, gid="bars")
    right.axhline(choice.chance, color="k", linestyle="--", linewidth=1.0, gid="chance")
    right.set_ylim(0, 1)
    right.set_ylabel("recall (share chosen right)")
    right.set_title(f"recall, 95% CI; chance {choice.chance:.2f}", fontsize=10)
    right.tick_params(axis="x", labelrotation=30)
    return fig


def bar_chart(analysis, path: str | os.PathLike) -> Path:
    """Write :func:`chart` to ``path`` (PNG or SVG)."""
    path = Path(path)
    chart(analysis).savefig(path, dpi=150)
    return path
