"""The numbers behind a gait, against their bounds: torques, joints, base, ground reaction force.

Why bounds on the same axes: a researcher's first question about an optimized gait is which
constraints are active; drawing ±torque_limit and the friction cone (|F_T| ≤ μ F_N as ±μ F_N) on
the trajectories answers it at a glance. The impact, at t = step_time, is marked on every axis; the
post-impact velocities (``gait.v_plus``, before relabelling) are drawn there as open circles.

One axis per quantity, top to bottom: torque [N m], joint position [rad], joint velocity [rad/s],
base position and velocity [m, m/s] (when the robot has a floating base), ground reaction force [N].
Artists carry ``gid``s (``torque_limit``, ``friction_bound``, ``impact``) for tests and scripts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from gaitopt.model.robot import Robot
from gaitopt.results.gait import Gait

from ._common import is_base

AXIS_NAMES = "xyz"


def _mark_impact(ax: Axes, step_time: float) -> None:
    ax.axvline(step_time, color="0.4", linestyle=":", linewidth=1.2, gid="impact")


def result_plots(
    gait: Gait,
    robot: Robot,
    path: str | Path | None = None,
    *,
    dpi: float = 120,
) -> Figure:
    """The gait's trajectories with their limits, one axis per quantity; saved (PNG) if ``path``."""
    t = np.asarray(gait.times, dtype=float)
    T = gait.step_time
    names = list(gait.coordinate_names) or list(robot.coordinate_names)
    joints = [i for i, n in enumerate(names) if not is_base(robot, n)]
    base = [i for i, n in enumerate(names) if is_base(robot, n)]
    panels = ["torque", "position", "velocity", *(["base"] if base else []), "force"]

    fig = Figure(figsize=(8.0, 2.0 * len(panels) + 0.5), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    ax_of = dict(zip(panels, axes, strict=True))
    spec = gait.spec
    colours = [f"C{k}" for k in range(10)]

    ax = ax_of["torque"]
    for k, name in enumerate(robot.description.actuated[: gait.u.shape[1]]):
        ax.plot(t, gait.u[:, k], color=colours[k % 10], label=name)
    for limit in sorted(set(spec.torque_limits_of(robot.description.actuated))):  # per joint
        for sign in (1, -1):
            ax.axhline(
                sign * limit,
                color="r",
                linestyle="--",
                linewidth=1,
                gid="torque_limit",
                label=f"±{limit:g} N m limit" if sign > 0 else None,
            )
    ax.set_ylabel("torque [N m]")

    # Joint q index: a quaternion base has one q more than v coordinates before the joints.
    shift = gait.q.shape[1] - gait.v.shape[1]
    ax = ax_of["position"]
    for c, i in enumerate(joints):
        ax.plot(t, gait.q[:, i + shift], color=colours[c % 10], label=names[i])
    ax.set_ylabel("joint position [rad]")

    ax = ax_of["velocity"]
    for c, i in enumerate(joints):
        ax.plot(t, gait.v[:, i], color=colours[c % 10], label=names[i])
        ax.plot([T], [gait.v_plus[i]], "o", mfc="none", color=colours[c % 10], gid="v_plus")
    ax.set_ylabel("joint velocity [rad/s]")

    if base:
        ax = ax_of["base"]
        for c, i in enumerate(base):
            if not shift:
                ax.plot(t, gait.q[:, i], color=colours[c % 10], label=names[i])
            ax.plot(
                t, gait.v[:, i], color=colours[c % 10], linestyle="--", label=f"{names[i]} rate"
            )
        ax.set_ylabel("base [m, m/s]")

    ax = ax_of["force"]
    axes_ = robot.contact_axes
    lam = np.asarray(gait.lam, dtype=float)
    normal = lam[:, -1]
    for k, axis in enumerate(axes_):
        kind = "normal" if k == len(axes_) - 1 else "tangential"
        ax.plot(t, lam[:, k], color=colours[k % 10], label=f"F_{AXIS_NAMES[axis]} ({kind})")
    if len(axes_) > 2:
        tangential = np.linalg.norm(lam[:, :-1], axis=1)
        ax.plot(t, tangential, color="0.3", label="|F_T|")
    bound = spec.friction * normal
    ax.plot(
        t, bound, "r--", linewidth=1, gid="friction_bound", label=f"±μ F_N (μ={spec.friction:g})"
    )
    ax.plot(t, -bound, "r--", linewidth=1, gid="friction_bound")
    ax.set_ylabel("ground force [N]")
    ax.set_xlabel("time [s]")

    for ax in axes:
        _mark_impact(ax, T)
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="upper left", ncols=2)
    axes[0].text(
        T,
        0.97,
        "impact ",
        transform=axes[0].get_xaxis_transform(),
        fontsize=8,
        ha="right",
        va="top",
    )
    fig.suptitle(
        f"{robot.name}: step {gait.step_length:.3g} m in {T:.3g} s ({gait.speed:.3g} m/s), "
        f"cost {spec.cost_name}",
        fontsize=10,
    )
    if path is not None:
        fig.savefig(path, dpi=dpi)
    return fig
