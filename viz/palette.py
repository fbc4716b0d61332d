"""A palette of gaits (:mod:`gaitopt.styles.palette`) drawn: the study's snapshot figure and an
offline HTML gallery of animations."""

from __future__ import annotations

import html
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from gaitopt.styles import rules
from gaitopt.styles.palette import Palette
from gaitopt.styles.ranking import entry_robot

from .animation import export_html
from .snapshots import snapshot_figure


def title(palette: Palette, i: int) -> str:
    """Gait ``i``'s caption: its name with score and margin, or why it has none."""
    entry, fit, name = palette.entries[i], palette.fits[i], palette.names[i]
    if name:
        head = f"{name} ({fit.scores[name].score:.2f}, margin {rules.margin(fit.scores, name):.2f})"
    else:
        head = f"unnamed ({fit.verdict}: best {fit.best.label} {fit.best.score:.2f})"
    return f"{head}\nTL {entry.spec.step_length:.2f} m, {entry.spec.cost_name}"


def write_figure(palette: Palette, path, n: int = 8, columns: int = 3) -> str:
    """The study's figure: every chosen gait's snapshot overlay in one PNG or SVG, titled."""

    k = len(palette.entries)
    cols = min(columns, k)
    rows = -(-k // cols)
    fig = Figure(figsize=(4.2 * cols, 3.4 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    robots: dict = {}
    for i, entry in enumerate(palette.entries):
        ax = fig.add_subplot(rows, cols, i + 1)
        snapshot_figure(entry.gait(), entry_robot(entry, robots), n=n, ax=ax)
        ax.set_title(title(palette, i), fontsize=9)
    fig.savefig(path, dpi=120)
    palette.figure = str(path)
    return str(path)


def write_gallery(palette: Palette, directory) -> str:
    """An offline HTML gallery: one self-contained animation per gait, side by side."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    robots: dict = {}
    cells = []
    for i, entry in enumerate(palette.entries):
        name = f"gait-{i + 1}-{palette.names[i] or 'unnamed'}-{entry.id}.html"
        export_html(entry.gait(), entry_robot(entry, robots), directory / name)
        caption = html.escape(title(palette, i).replace("\n", " · "))
        cells.append(
            f'<figure><iframe src="{name}" title="{caption}"></iframe>'
            f"<figcaption>{caption}</figcaption></figure>"
        )
    page = directory / "index.html"
    page.write_text(
        "<!doctype html><meta charset=utf-8><title>gaitopt palette</title><style>"
        "body{font-family:sans-serif;margin:1em}main{display:flex;flex-wrap:wrap;gap:1em}"
        "figure{margin:0}iframe{width:360px;height:300px;border:1px solid #ccc}"
        "</style><h1>Palette</h1><main>" + "".join(cells) + "</main>",
        encoding="utf-8",
    )
    palette.gallery = str(page)
    return str(page)
