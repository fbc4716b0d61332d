"""Views of gaitopt gaits: meshcat animation and standalone HTML, the stick-figure study figure, and
trajectory plots against their limits.

``show`` is what ``gaitopt show FILE [--html OUT]`` runs: it needs only the gait file, because the
file carries the robot it was solved with (older files name a shipped robot).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import meshcat

from gaitopt.model.robot import Robot
from gaitopt.results.gait import Gait
from gaitopt.results.gait_robot import gait_robot

from ._common import as_steps
from .animation import RecordingWindow, animate, build_scene, close, export_html
from .meshcat_server import loopback_visualizer
from .plots import result_plots
from .snapshots import snapshot_figure

__all__ = [
    "RecordingWindow",
    "animate",
    "build_scene",
    "close",
    "export_html",
    "result_plots",
    "show",
    "snapshot_figure",
]


def show(
    gait_or_path: Gait | tuple[Gait, ...] | str | os.PathLike,
    robot: Robot | str | None = None,
    html: str | os.PathLike | None = None,
    open_browser: bool = True,
    *,
    block: bool = False,
    steps: int = 4,
    speed: float = 1.0,
) -> meshcat.Visualizer | Path:
    """Show a gait (or a ``.gait.npz`` file, or a stride's steps ``(A, B)``): write ``html`` if
    given, else serve it with meshcat.

    The robot defaults to the one the gait carries (:func:`gaitopt.results.gait_robot.gait_robot`;
    a ``robot.toml`` path or a :class:`Robot` overrides it). With a
    server, its URL is printed, the browser opened if ``open_browser``, and the visualizer returned
    (stop it with :func:`close`); ``block`` keeps serving until Ctrl-C, for a command-line tool
    whose exit would otherwise stop the server. With ``html``, the file's path is returned.
    """
    gait = gait_or_path
    if isinstance(gait_or_path, str | os.PathLike):
        gait = Gait.load(gait_or_path)
    robot = gait_robot(as_steps(gait)[0], robot)
    if html is not None:
        out = export_html(gait, robot, html, steps=steps, speed=speed)
        print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB, plays offline)")
        return out
    vis = loopback_visualizer()  # prints its URL; listens on 127.0.0.1, ends with us
    animate(gait, robot, vis, steps=steps, speed=speed)
    if open_browser:
        vis.open()
    if block:
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
        finally:
            close(vis)
    return vis
