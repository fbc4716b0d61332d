"""The study's figure: one step as a stroboscopic stick figure (matplotlib, Agg, no display).

Why a stick figure: overlaid at increasing opacity, the links' lines show the whole step's motion
in one printable image (later instants darker), which an animation cannot do on paper. Every line
is a URDF link (yourdfpy) placed by numeric Pinocchio forward kinematics, so the figure shows the
model that was optimized, not a hand-drawn approximation.

Each drawn artist has a ``gid`` (``link:<name>:<instant>``, ``base_up:<instant>``, ``swing_path``,
``stance_foot``, ``ground``) so that tests and scripts can find it; SVG output keeps them as
element ids.

A 3D base (free-flyer or Euler root) also gets a short dotted line along its own z axis
(``base_up``): a pelvis is drawn as its hip-to-hip bones, which a pitch about that line leaves
where they are, so without it a base tipped on its side would look upright.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from gaitopt.model.robot import Robot
from gaitopt.results.gait import Gait

from ._common import (
    DEFAULT_RGBA,
    as_steps,
    frame_poses,
    frame_positions,
    interpolator,
    relabel,
    robot_links,
)

#: Which world axes each projection puts horizontally and vertically.
PROJECTIONS: dict[str, tuple[int, int]] = {"xz": (0, 2), "yz": (1, 2), "xy": (0, 1)}
SUFFIXES = (".png", ".svg")
AXIS_NAMES = "xyz"


def snapshot_times(gait: Gait, n: int) -> np.ndarray:
    """The ``n`` evenly spaced instants of the step that the figure draws (both ends included)."""
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    return np.linspace(float(gait.times[0]), float(gait.times[-1]), n)


#: The panels of a 3D robot's figure: side, front and top, so that tilt and sway show.
VIEWS_3D = ("xz", "yz", "xy")
VIEW_NAMES = {"xz": "side", "yz": "front", "xy": "top"}


def default_projections(robot: Robot) -> tuple[str, ...]:
    """The side view for a planar robot; side, front and top for one with a lateral base."""
    return VIEWS_3D if "base_y" in robot.coordinate_names else ("xz",)


def snapshot_figure(
    gait: Gait | tuple[Gait, ...],
    robot: Robot,
    n: int = 8,
    path: str | Path | None = None,
    projection: str | tuple[str, ...] | None = None,
    *,
    figsize: tuple[float, float] | None = None,
    dpi: float = 150,
    ax=None,
) -> Figure:
    """Draw the robot's links at ``n`` instants of one step; save as PNG or SVG if ``path`` is given.

    ``projection`` names the plane: "xz" (side view), "yz" (front) or "xy" (top), or a tuple of
    them, one panel each; by default the side view for a planar robot and all three for a 3D one
    (see :func:`default_projections`). ``gait`` may be a stride's steps ``(A, B)``: both are
    drawn, B where A ends. The PNG is ``figsize × dpi`` pixels; without ``figsize`` it is 6 in
    wide (9 for three panels) and as tall as the drawing's aspect ratio needs. ``ax`` draws one
    projection (the side view by default) into an existing matplotlib axes instead (e.g. one panel
    of a palette figure); its figure is returned.
    """
    views = _views(robot, projection, ax)
    if path is not None and Path(path).suffix.lower() not in SUFFIXES:
        raise ValueError(f"snapshot path must end in .png or .svg, got {path}")
    cycle = as_steps(gait)
    drawing = _Drawing(cycle, robot, n)
    if ax is not None:
        fig, axes = ax.figure, [ax]
    else:
        fig, axes = _panels(drawing, views, figsize, dpi)
    for view, panel in zip(views, axes, strict=True):
        drawing.draw(panel, *PROJECTIONS[view])
        if len(views) > 1:
            panel.set_title(f"{VIEW_NAMES[view]} ({view[0]}-{view[1]})", fontsize=9)
    first = cycle[0]
    what = "one step" if len(cycle) == 1 else f"a stride of {len(cycle)} steps"
    each = "" if len(cycle) == 1 else " each"
    title = (
        f"{robot.name}: {what}, {n} instants over {first.step_time:.3g} s{each}, "
        f"step length {first.step_length:.3g} m"
    )
    if len(views) > 1:
        fig.suptitle(title, fontsize=10)
    else:
        axes[0].set_title(title, fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=dpi)
    return fig


def _views(robot: Robot, projection, ax) -> tuple[str, ...]:
    if projection is None:
        views = ("xz",) if ax is not None else default_projections(robot)
    else:
        views = (projection,) if isinstance(projection, str) else tuple(projection)
    bad = [v for v in views if v not in PROJECTIONS]
    if bad or not views or (ax is not None and len(views) > 1):
        raise ValueError(
            f"projection must be one of {', '.join(PROJECTIONS)} (one with ax=), got {projection!r}"
        )
    return views


class _Drawing:
    """Every segment of the figure in world coordinates, and the feet's paths, for any plane."""

    def __init__(self, cycle: tuple[Gait, ...], robot: Robot, n: int) -> None:
        links = [(link, link.segments()) for link in robot_links(robot)]
        self.links = [(link, segs) for link, segs in links if segs]
        self.rgba_of = {link.name: link.rgba for link, _ in self.links}
        self.n_instants = n * len(cycle)
        self.segments = []  # (instant, link, start, end)
        self.ups = []  # (instant, start, end): the base's z axis (3D bases only)
        self.swing_paths, self.stance_points = [], []
        d = robot.description
        first = cycle[0].spec
        for k, gait in enumerate(cycle):
            q_of = interpolator(gait, robot)

            def moved(q, k=k):
                return relabel(robot, q, k, first.step_length, first.step_width, first.turning)

            configs = moved(q_of(snapshot_times(gait, n)))
            poses = frame_poses(robot, configs, [link.frame_id for link, _ in self.links])
            if d.root_joint in ("free-flyer", "floating-euler"):
                self.ups += [(k * n + i, *ends) for i, ends in enumerate(_base_up(robot, configs))]
            for i in range(n):
                for j, (link, segments) in enumerate(self.links):
                    for a, b in segments:
                        pa = (poses[i, j] @ np.append(a, 1.0))[:3]
                        pb = (poses[i, j] @ np.append(b, 1.0))[:3]
                        self.segments.append((k * n + i, link, pa, pb))
            dense = moved(q_of(np.linspace(float(gait.times[0]), float(gait.times[-1]), 200)))
            pos = frame_positions(robot, dense, list(d.feet))
            stance, swing = d.feet if k % 2 == 0 else d.feet[::-1]  # relabelled: legs swapped
            self.swing_paths.append(pos[swing])
            self.stance_points.append(pos[stance][0])

    def span(self, h: int, v: int) -> np.ndarray:
        """The drawing's extent in a plane (with a margin): (horizontal, vertical) metres."""
        corners = np.array([p[[h, v]] for _, _, pa, pb in self.segments for p in (pa, pb)])
        return np.ptp(corners, axis=0) + 0.1 * np.ptp(corners, axis=0).max()

    def draw(self, ax, h: int, v: int) -> None:
        last = max(self.n_instants - 1, 1)
        for i, link, pa, pb in self.segments:
            rgba = link.rgba or self.rgba_of.get(link.parent or "") or DEFAULT_RGBA
            ax.plot(
                [pa[h], pb[h]],
                [pa[v], pb[v]],
                color=rgba[:3],
                alpha=1.0 if self.n_instants == 1 else 0.15 + 0.85 * i / last,  # later: darker
                linewidth=2.5,
                solid_capstyle="round",
                gid=f"link:{link.name}:{i}",
            )
        for i, start, end in self.ups:
            ax.plot(
                [start[h], end[h]],
                [start[v], end[v]],
                ":",
                color="0.25",
                alpha=1.0 if self.n_instants == 1 else 0.15 + 0.85 * i / last,
                linewidth=1.5,
                gid=f"base_up:{i}",
            )
        for k, (swing, stance) in enumerate(zip(self.swing_paths, self.stance_points, strict=True)):
            suffix = "" if k == 0 else f":{k}"
            ax.plot(
                swing[:, h],
                swing[:, v],
                "--",
                color="0.3",
                linewidth=1.0,
                gid="swing_path" + suffix,
            )
            ax.plot(
                stance[h], stance[v], "^", color="0.2", markersize=6, gid="stance_foot" + suffix
            )
        ax.set_aspect("equal")
        ax.set_xlabel(f"{AXIS_NAMES[h]} [m]")
        ax.set_ylabel(f"{AXIS_NAMES[v]} [m]")
        if v == 2:  # a vertical axis: show the ground
            ax.axhline(0.0, color="k", linewidth=1.0, gid="ground")
            y0, y1 = ax.get_ylim()
            ax.set_ylim(min(y0, -0.05 * (y1 - y0)), y1)
            ax.axhspan(ax.get_ylim()[0], 0.0, color="0.92", zorder=0)


def _base_up(robot: Robot, configs: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The base's z axis at each configuration, from its origin, a third of a leg long."""
    import pinocchio as pin

    from gaitopt.model.robot import leg_length

    length = leg_length(robot) / 3.0
    data = robot.model.createData()
    out = []
    for q in configs:
        pin.forwardKinematics(robot.model, data, q)
        placement = data.oMi[1]
        out.append(
            (
                placement.translation.copy(),
                placement.translation + length * placement.rotation[:, 2],
            )
        )
    return out


def _panels(drawing: _Drawing, views: tuple[str, ...], figsize, dpi) -> tuple[Figure, list]:
    """A figure with one axes per view: one panel as tall as its drawing needs; side, front and
    top as an engineer's drawing (front beside the side view, top below it), sized by the spans."""
    spans = {view: drawing.span(*PROJECTIONS[view]) for view in views}
    if figsize is None:
        if len(views) == 1:
            (span,) = spans.values()
            figsize = (6.0, float(np.clip(5.2 * span[1] / max(span[0], 1e-9) + 0.8, 2.0, 7.0)))
        else:  # 9 in wide, as tall as side over top (and front beside them) need
            width, height = spans["xz"][0] + spans["yz"][0], spans["xz"][1] + spans["xy"][1]
            figsize = (9.0, float(np.clip(8.2 * height / max(width, 1e-9) + 0.8, 4.0, 10.0)))
    fig = Figure(figsize=figsize, dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    if set(views) != set(VIEWS_3D) or len(views) != 3:
        return fig, [fig.add_subplot(1, len(views), i + 1) for i in range(len(views))]
    x, z = spans["xz"]
    y = max(spans["yz"][0], spans["xy"][1])
    grid = fig.add_gridspec(2, 2, width_ratios=[x, y], height_ratios=[z, y])
    panels = {"xz": fig.add_subplot(grid[0, 0]), "yz": fig.add_subplot(grid[0, 1])}
    panels["xy"] = fig.add_subplot(grid[1, 0])
    return fig, [panels[view] for view in views]
