"""Robot designs compared by the styles they admit: which knobs and step lengths walk, and where
their verified gaits lie in the shared style space (see :func:`gaitopt.compare.design_styles`)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

COLOURS = ("tab:green", "tab:blue", "tab:orange", "tab:red", "tab:purple", "tab:brown")


def design_figure(rows, path: str | os.PathLike) -> Path:
    """Two panels: per design, the knob × step-length points that walk (filled: verified, open:
    tried); and the designs' verified gaits on the style space's first two principal components,
    each design's convex hull outlined, with its hull volume (in the first components) in the
    legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.spatial import ConvexHull, QhullError

    knobs = sorted({k for r in rows for k in r.tried})
    fig, (walk, space) = plt.subplots(1, 2, figsize=(13, 1.8 + 0.45 * len(knobs) * len(rows)))
    offsets = np.linspace(-0.25, 0.25, len(rows)) if len(rows) > 1 else [0.0]
    for row, offset, colour in zip(rows, offsets, COLOURS, strict=False):
        for k, knob in enumerate(knobs):
            y = k + offset
            tried = row.tried.get(knob, [])
            walked = row.walks.get(knob, [])
            walk.scatter(tried, [y] * len(tried), facecolors="none", edgecolors=colour, s=22)
            walk.scatter(
                walked, [y] * len(walked), color=colour, s=22, label=row.robot if k == 0 else None
            )
        points = np.array(row.coordinates)
        if not len(points):
            continue
        space.scatter(
            points[:, 0],
            points[:, 1],
            color=colour,
            s=14,
            alpha=0.7,
            label=f"{row.robot}: {row.gaits} gaits, volume {row.volume:.3g}",
        )
        try:
            hull = ConvexHull(points)
            loop = np.append(hull.vertices, hull.vertices[0])
            space.plot(points[loop, 0], points[loop, 1], color=colour, lw=1)
        except (QhullError, ValueError):  # too few or flat points: no outline
            pass
    walk.set_yticks(range(len(knobs)), knobs)
    walk.set_xlabel("step length TL (m)")
    walk.set_title("knobs and step lengths that walk (filled: verified)")
    walk.legend(loc="upper right", fontsize=8)
    space.set_xlabel("style PC 1 (standardized descriptors)")
    space.set_ylabel("style PC 2")
    space.set_title("verified gaits in the shared style space")
    space.legend(fontsize=8)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
