"""The style map: a library's verified gaits as points in 2-D, near where they look alike.

The plane is the first two principal components (scikit-learn's PCA) of the standardised
descriptors (:func:`gaitopt.styles.palette.descriptor_matrix`): the two directions in which the
library's gaits differ most. Each point carries every label's score and the gait's own label
(:func:`gaitopt.styles.rules.fit`: best by a margin, else ``"tie"`` or ``"none"``); the map colours
points by that, or by one label's score.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gaitopt.styles import rules
from gaitopt.styles.palette import descriptor_matrix
from gaitopt.styles.ranking import features, verified_entries


def embed(x: np.ndarray) -> tuple[np.ndarray, list[float]]:
    """2-D coordinates of the rows of ``x`` and the variance ratio each axis explains."""
    from sklearn.decomposition import PCA

    n = min(2, *x.shape)
    pca = PCA(n_components=n)
    xy = pca.fit_transform(x) if len(x) > 1 else np.zeros((len(x), n))
    ratio = [float(r) for r in getattr(pca, "explained_variance_ratio_", [0.0] * n)]
    if xy.shape[1] < 2:  # one descriptor (or one gait): a line
        xy = np.column_stack([xy, np.zeros(len(xy))])
        ratio.append(0.0)
    return xy, ratio


def style_map(library) -> dict[str, Any]:
    """The map as JSON-able data: ``{"points": [{"id", "x", "y", "best", "margin", "reason",
    "scores", "step_length", "cost"}...], "explained": [r1, r2], "labels": [...]}``; ``best`` is
    the gait's own label, ``"tie"`` or ``"none"`` (:attr:`~gaitopt.styles.rules.Fit.verdict`)."""
    entries = verified_entries(library)
    robots: dict = {}
    rows = [features(e, robots) for e in entries]
    xy, ratio = embed(descriptor_matrix(rows))
    points = []
    for e, f, (x, y) in zip(entries, rows, xy, strict=True):
        fit = rules.fit(f)
        points.append(
            {
                "id": e.id,
                "x": float(x),
                "y": float(y),
                "best": fit.verdict,
                "margin": fit.margin,
                "reason": fit.describe(),
                "scores": {k: s.score for k, s in fit.scores.items()},
                "step_length": e.spec.step_length,
                "cost": e.spec.cost_name,
            }
        )
    return {"points": points, "explained": ratio, "labels": list(rules.RULES)}


def style_map_png(library, path, color: str | None = None) -> str:
    """The map as a PNG: coloured by best label, or by ``color``'s score."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    key = rules.label(color).name if color else None
    data = style_map(library)
    pts = data["points"]
    fig = Figure(figsize=(6.5, 5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    x, y = np.array([p["x"] for p in pts]), np.array([p["y"] for p in pts])
    if key:
        c = [p["scores"][key] for p in pts]
        sc = ax.scatter(x, y, c=c, cmap="viridis", vmin=0, vmax=1, s=28)
        fig.colorbar(sc, ax=ax, label=f"{key} score")
    else:
        import matplotlib

        cmap = matplotlib.colormaps["tab10"]
        colours = {name: cmap(i % 10) for i, name in enumerate(data["labels"])}
        colours.update({"tie": "0.45", "none": "0.8"})
        for name, colour in colours.items():
            sel = [j for j, p in enumerate(pts) if p["best"] == name]
            if sel:
                ax.scatter(x[sel], y[sel], color=colour, s=28, label=name)
        ax.legend(title="own label", fontsize=8)
    r = data["explained"]
    ax.set_xlabel(f"PC 1 ({100 * r[0]:.0f} % of variance)")
    ax.set_ylabel(f"PC 2 ({100 * r[1]:.0f} % of variance)")
    ax.set_title(f"style map of {len(pts)} verified gaits", fontsize=10)
    fig.savefig(path, dpi=120)
    return str(path)
