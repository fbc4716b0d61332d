"""The study's figure: one step as a stroboscopic stick figure (matplotlib, Agg, no display).

Why a stick figure: overlaid at increasing opacity, the links' lines show the whole step's motion
in one printable image (later instants darker), which an animation cannot do on paper. Every line
is a URDF link (yourdfpy) placed by numeric Pinocchio forward kinematics, so the figure shows the
model that was optimized, not a hand-drawn approximation.

Each drawn artist has a ``gid`` (``link:<name>:<instant>``, ``swing_path``, ``stance_foot``,
``ground``) so that tests and scripts can find it; SVG output keeps them as element ids.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from gaitopt.model.robot import Robot
from gaitopt.results.gait import Gait

from ._common import DEFAULT_RGBA, frame_poses, frame_positions, interpolator, robot_links

#: Which world axes each projection puts horizontally and vertically.
PROJECTIONS: dict[str, tuple[int, int]] = {"xz": (0, 2), "yz": (1, 2), "xy": (0, 1)}
SUFFIXES = (".png", ".svg")
AXIS_NAMES = "xyz"


def snapshot_times(gait: Gait, n: int) -> np.ndarray:
    """The ``n`` evenly spaced instants of the step that the figure draws (both ends included)."""
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    return np.linspace(float(gait.times[0]), float(gait.times[-1]), n)


def snapshot_figure(
    gait: Gait,
    robot: Robot,
    n: int = 8,
    path: str | Path | None = None,
    projection: str = "xz",
    *,
    figsize: tuple[float, float] | None = None,
    dpi: float = 150,
    ax=None,
) -> Figure:
    """Draw the robot's links at ``n`` instants of one step; save as PNG or SVG if ``path`` is given.

    ``projection`` names the plane: "xz" (side view, the default), "yz" (front) or "xy" (top). The
    PNG is ``figsize × dpi`` pixels; without ``figsize`` it is 6 in wide and as tall as the drawing's
    aspect ratio needs (so a side view has no empty bands). ``ax`` draws into an existing
    matplotlib axes instead (e.g. one panel of a palette figure); its figure is returned.
    """
    if projection not in PROJECTIONS:
        raise ValueError(f"projection must be one of {', '.join(PROJECTIONS)}, got {projection!r}")
    if path is not None and Path(path).suffix.lower() not in SUFFIXES:
        raise ValueError(f"snapshot path must end in .png or .svg, got {path}")
    h, v = PROJECTIONS[projection]
    links = [(link, link.segments()) for link in robot_links(robot)]
    links = [(link, segs) for link, segs in links if segs]
    rgba_of = {link.name: link.rgba for link, _ in links}

    times = snapshot_times(gait, n)
    q_of = interpolator(gait)
    configs = q_of(times)
    poses = frame_poses(robot, configs, [link.frame_id for link, _ in links])

    # Every drawn segment in world coordinates: (instant, link index, name, start, end).
    drawn = []
    for i in range(n):
        for j, (link, segments) in enumerate(links):
            for a, b in segments:
                pa = (poses[i, j] @ np.append(a, 1.0))[:3]
                pb = (poses[i, j] @ np.append(b, 1.0))[:3]
                drawn.append((i, link, pa, pb))

    if ax is not None:
        fig = ax.figure
    elif figsize is None:
        corners = np.array([p[[h, v]] for _, _, pa, pb in drawn for p in (pa, pb)])
        span = np.ptp(corners, axis=0) + 0.1 * np.ptp(corners, axis=0).max()
        figsize = (6.0, float(np.clip(5.2 * span[1] / max(span[0], 1e-9) + 0.8, 2.0, 7.0)))
    if ax is None:
        fig = Figure(figsize=figsize, dpi=dpi, layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
    for i, link, pa, pb in drawn:
        rgba = link.rgba or rgba_of.get(link.parent or "") or DEFAULT_RGBA
        ax.plot(
            [pa[h], pb[h]],
            [pa[v], pb[v]],
            color=rgba[:3],
            alpha=1.0 if n == 1 else 0.15 + 0.85 * i / (n - 1),  # later instants darker
            linewidth=2.5,
            solid_capstyle="round",
            gid=f"link:{link.name}:{i}",
        )

    d = robot.description
    dense = q_of(np.linspace(float(gait.times[0]), float(gait.times[-1]), 200))
    pos = frame_positions(robot, dense, list(d.feet))
    swing, stance = pos[d.feet[1]], pos[d.feet[0]]
    ax.plot(swing[:, h], swing[:, v], "--", color="0.3", linewidth=1.0, gid="swing_path")
    ax.plot(stance[0, h], stance[0, v], "^", color="0.2", markersize=6, gid="stance_foot")

    ax.set_aspect("equal")
    ax.set_xlabel(f"{AXIS_NAMES[h]} [m]")
    ax.set_ylabel(f"{AXIS_NAMES[v]} [m]")
    if v == 2:  # a vertical axis: show the ground
        ax.axhline(0.0, color="k", linewidth=1.0, gid="ground")
        y0, y1 = ax.get_ylim()
        ax.set_ylim(min(y0, -0.05 * (y1 - y0)), y1)
        ax.axhspan(ax.get_ylim()[0], 0.0, color="0.92", zorder=0)
    ax.set_title(
        f"{robot.name}: one step, {n} instants over {gait.step_time:.3g} s, "
        f"step length {gait.step_length:.3g} m",
        fontsize=10,
    )
    if path is not None:
        fig.savefig(path, dpi=dpi)
    return fig
