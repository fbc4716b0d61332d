"""A sweep library at a glance: a step length × cost map of the lowest-cost gait's step time (or any
metric)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from gaitopt.library.store import Library


def heat_map(library: str | os.PathLike, path: str | os.PathLike, metric: str = "step_time"):
    """A step length × cost map of the lowest-cost branch's ``metric`` (blank: infeasible)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    best: dict[tuple[str, float], tuple[float, float]] = {}
    with Library(library, readonly=True) as store:
        entries = store.query(success=True)
    for e in entries:
        if (e.summary.get("stride") or {}).get("step") == "B":
            continue  # a stride is shown by its step A
        key = (e.spec.cost_name, round(e.spec.step_length, 6))
        value = e.summary.get(metric, e.metrics.get(metric))
        if key not in best or e.summary["cost"] < best[key][0]:
            best[key] = (e.summary["cost"], value)
    costs = sorted({k[0] for k in best})
    steps = sorted({k[1] for k in best})
    grid = np.full((len(costs), len(steps)), np.nan)
    for (c, s), (_, value) in best.items():
        grid[costs.index(c), steps.index(s)] = value
    fig, ax = plt.subplots(figsize=(10, 1.2 + 0.5 * len(costs)))
    mesh = ax.pcolormesh(steps, range(len(costs)), grid, shading="nearest", cmap="viridis")
    ax.set_yticks(range(len(costs)), costs)
    ax.set_xlabel("step length TL (m)")
    fig.colorbar(mesh, ax=ax, label=metric)
    ax.set_title(f"{metric} of the lowest-cost gait per point")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)
