"""A gait in meshcat: the robot's URDF visuals walking several steps, as one meshcat Animation.

Why a meshcat Animation (``meshcat.animation.Animation`` sent with ``set_animation``) rather than a
Python loop of ``set_transform`` calls: the browser plays it by itself, with meshcat's own play /
pause / scrub / speed controls, and it survives in ``static_html()``, so one HTML file replays the
walk with no server and no Python.

Scene layout (under ``<vis>/gaitopt``): ``robot/<link>`` one group per URDF link, animated with the
link's world pose; its children ``visual_<i>`` hold the URDF visuals at their origins (links with no
visual get a default look: a sphere at the link origin and capsules to its child joints);
``ground``; ``traces/<frame>`` line strips of both feet and the hip over the whole walk.

How meshcat 0.3.2's ``static_html`` works (read from its source): ``Visualizer.static_html`` asks the
zmq server for its scene tree, which stores the last ``set_object``/``set_property``/
``set_transform`` per path and the last ``set_animation`` (at the root path), and inlines
``main.min.js`` (≈ 850 kB) plus each stored command as a base64 msgpack ``data:`` URL. So a static
file needs a running server (``export_html`` starts one on 127.0.0.1 and stops it), and the
animation command is replayed first; that is fine because the viewer's animator targets the path's
group node, which it creates on demand before the geometry arrives.
"""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path
from typing import Any

import meshcat
import meshcat.geometry as g
import numpy as np
import umsgpack
from meshcat.animation import Animation

from gaitopt.model.robot import Robot
from gaitopt.results.gait import Gait

from ._common import (
    DEFAULT_RGBA,
    Link,
    Visual,
    frame_poses,
    frame_positions,
    robot_links,
    robot_scale,
    walk,
)
from .meshcat_server import loopback_visualizer

ROOT = "gaitopt"
#: Rotation taking meshcat's (three.js) cylinder axis, y, onto the URDF's, z.
_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
GROUND_RGBA = (0.86, 0.86, 0.84, 1.0)
TRACE_COLOURS = {"hip": 0x555555}


class RecordingWindow:
    """A meshcat window that keeps the commands instead of sending them to a server.

    Why: ``meshcat.Visualizer(window=RecordingWindow())`` builds exactly the messages a server would
    receive (each is packed and unpacked with msgpack like the real transport), with no server,
    socket or browser: for tests, and for inspecting what a scene sends.
    """

    web_url = "about:blank"

    def __init__(self) -> None:
        self.commands: list[dict[str, Any]] = []

    def send(self, command: Any) -> None:
        self.commands.append(umsgpack.unpackb(umsgpack.packb(command.lower())))

    def of_type(self, kind: str) -> list[dict[str, Any]]:
        """The recorded commands of one type (``"set_object"``, ``"set_animation"``, …)."""
        return [c for c in self.commands if c["type"] == kind]

    def open(self) -> RecordingWindow:
        return self


def _colour(rgba: tuple[float, ...] | None) -> tuple[int, float]:
    """A meshcat material colour (0xRRGGBB) and opacity from URDF RGBA."""
    r, gr, b, a = rgba if rgba is not None else DEFAULT_RGBA
    hexa = (int(round(255 * r)) << 16) | (int(round(255 * gr)) << 8) | int(round(255 * b))
    return hexa, float(a)


def _material(rgba: tuple[float, ...] | None) -> g.MeshPhongMaterial:
    colour, opacity = _colour(rgba)
    return g.MeshPhongMaterial(color=colour, opacity=opacity, transparent=opacity < 1.0)


def _geometry(visual: Visual) -> tuple[g.Geometry, np.ndarray] | None:
    """meshcat geometry for a URDF visual and the transform to apply within the link frame."""
    if visual.kind == "box":
        return g.Box(list(visual.size)), visual.origin
    if visual.kind == "sphere":
        return g.Sphere(visual.size[0]), visual.origin
    if visual.kind == "cylinder":
        radius, length = visual.size
        return g.Cylinder(length, radius), visual.origin @ _Y_TO_Z
    if visual.kind == "mesh" and visual.filename and Path(visual.filename).is_file():
        loaders = {
            ".stl": g.StlMeshGeometry,
            ".obj": g.ObjMeshGeometry,
            ".dae": g.DaeMeshGeometry,
        }
        loader = loaders.get(Path(visual.filename).suffix.lower())
        if loader is not None:
            return loader.from_file(visual.filename), visual.origin @ np.diag([*visual.size, 1.0])
    return None


def _capsule(vis: meshcat.Visualizer, start: np.ndarray, end: np.ndarray, radius: float, mat):
    """A capsule from ``start`` to ``end`` (link frame): a cylinder and two end spheres."""
    axis = end - start
    length = float(np.linalg.norm(axis))
    y = axis / length
    helper = np.array([1.0, 0, 0]) if abs(y[0]) < 0.9 else np.array([0, 0, 1.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, y, np.cross(x, y)])
    pose[:3, 3] = (start + end) / 2
    vis["body"].set_object(g.Cylinder(length, radius), mat)
    vis["body"].set_transform(pose)
    for name, point in (("start", start), ("end", end)):
        vis[name].set_object(g.Sphere(radius), mat)
        vis[name].set_transform(_translation(point))


def _translation(p: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = p
    return t


def _draw_link(vis: meshcat.Visualizer, link: Link, radius: float, rgba) -> bool:
    """Set the link's visual objects under ``vis``; returns whether anything was drawn."""
    drawn = False
    for i, visual in enumerate(link.visuals):
        made = _geometry(visual)
        if made is None:
            continue
        geometry, pose = made
        vis[f"visual_{i}"].set_object(geometry, _material(visual.rgba))
        vis[f"visual_{i}"].set_transform(pose)
        drawn = True
    if drawn:
        return True
    # The default look: a joint ball at the origin and a capsule to each child joint.
    mat = _material(rgba)
    vis["default/joint"].set_object(g.Sphere(radius), mat)
    for j, child in enumerate(link.children):
        if np.linalg.norm(child) > 2 * radius:
            _capsule(vis[f"default/bone_{j}"], np.zeros(3), np.asarray(child), 0.6 * radius, mat)
    return True


def build_scene(
    vis: meshcat.Visualizer,
    gait: Gait | tuple[Gait, ...],
    robot: Robot,
    steps: int = 4,
    speed: float = 1.0,
    traces: bool = True,
    fps: float = 30.0,
) -> Animation:
    """Draw robot, ground and traces under ``vis/gaitopt`` and return the walk's Animation.

    The Animation has one clip per link, keyed at ``fps`` samples per second of gait time; its
    clips play at ``fps * speed`` frames per second, so ``speed=2`` walks twice as fast. ``gait``
    may be a stride's steps ``(A, B)``, which then alternate (see :func:`viz._common.walk`).
    """
    if speed <= 0:
        raise ValueError(f"speed must be positive, got {speed}")
    links = robot_links(robot)
    times, configs, _ = walk(gait, robot, steps, fps)
    poses = frame_poses(robot, configs, [link.frame_id for link in links])
    scale = robot_scale(robot, configs[0])
    radius = 0.025 * scale

    root = vis[ROOT]
    root.delete()
    rgba_of = {link.name: link.rgba for link in links}
    for j, link in enumerate(links):
        rgba = link.rgba or rgba_of.get(link.parent or "") or DEFAULT_RGBA
        _draw_link(root["robot"][link.name], link, radius, rgba)
        root["robot"][link.name].set_transform(poses[0, j])

    # Ground: a slab whose top face is z = 0, spanning the walk with a margin.
    d = robot.description
    feet = frame_positions(robot, configs, [*d.feet, d.hip_frame])
    xs = np.concatenate([p[:, 0] for p in feet.values()])
    ys = np.concatenate([p[:, 1] for p in feet.values()])
    x0, x1 = xs.min() - scale, xs.max() + scale
    y_mid = float((ys.min() + ys.max()) / 2)
    width = float(ys.max() - ys.min()) + 1.5 * scale
    thickness = 0.02 * scale
    root["ground"].set_object(g.Box([x1 - x0, width, thickness]), _material(GROUND_RGBA))
    root["ground"].set_transform(_translation([(x0 + x1) / 2, y_mid, -thickness / 2]))
    vis["/Grid"].set_property("visible", False)  # the slab replaces meshcat's grid at z = 0

    if traces:
        for name, points in feet.items():
            link_rgba = next(
                (rgba_of[k] for k in (name, _parent_of(links, name)) if rgba_of.get(k)), None
            )
            colour = TRACE_COLOURS.get(name, _colour(link_rgba)[0])
            geometry = g.PointsGeometry(np.asarray(points, dtype=np.float32).T)
            line = g.Line(geometry, g.LineBasicMaterial(color=colour, linewidth=2.0))
            root["traces"][name].set_object(line)

    # Camera: side view from -y (x to the right, z up), aimed at the middle of the walk.
    centre = [float((xs.min() + xs.max()) / 2), y_mid, 0.5 * scale]
    distance = max(2.5 * scale, 0.8 * float(xs.max() - xs.min()))
    vis["/Cameras/default"].set_transform(_translation(centre))
    # The camera's parent "rotated" turns three.js's y-up into z-up: (a, b, c) -> world (a, -c, b).
    vis["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 0.3 * scale, distance])

    animation = Animation(default_framerate=fps * speed)
    for i, t in enumerate(times):
        with animation.at_frame(root, float(t * fps)) as frame:
            for j, link in enumerate(links):
                frame["robot"][link.name].set_transform(poses[i, j])
    return animation


def _parent_of(links: list[Link], name: str) -> str | None:
    return next((link.parent for link in links if link.name == name), None)


def animate(
    gait: Gait | tuple[Gait, ...],
    robot: Robot,
    vis: meshcat.Visualizer | None = None,
    steps: int = 4,
    speed: float = 1.0,
    traces: bool = True,
    *,
    fps: float = 30.0,
    loop: bool = True,
) -> meshcat.Visualizer:
    """Show ``steps`` steps of the gait in meshcat and start playing them; returns the visualizer.

    Without ``vis`` a meshcat server is started (it prints its URL; it listens on 127.0.0.1).
    ``loop`` repeats the walk forever; otherwise it plays once and holds the last pose.
    """
    if vis is None:
        vis = loopback_visualizer()
    animation = build_scene(vis, gait, robot, steps=steps, speed=speed, traces=traces, fps=fps)
    vis.set_animation(animation, play=True, repetitions=float("inf") if loop else 1)
    return vis


def close(vis: meshcat.Visualizer) -> None:
    """Stop the meshcat server this visualizer started, if any.

    Why not ``vis.close()``: in meshcat 0.3.2 it calls ``ViewerWindow.close``, which does not exist.
    """
    window = vis.window
    proc = getattr(window, "server_proc", None)
    socket = getattr(window, "zmq_socket", None)
    if socket is not None:
        socket.close(linger=0)
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait()


_EXTERNAL_SCRIPT = re.compile(r"<script[^>]*\bsrc\s*=\s*[\"']?\s*(https?:)?//", re.IGNORECASE)


def export_html(gait: Gait | tuple[Gait, ...], robot: Robot, path: str | Path, **kw: Any) -> Path:
    """Write a self-contained HTML file that plays the walk with no server (``kw`` → :func:`animate`).

    Uses meshcat's own ``static_html()`` (viewer JavaScript inlined, scene as data URLs); a
    temporary meshcat server on 127.0.0.1 holds the scene while the file is made.
    """
    path = Path(path)
    with contextlib.redirect_stdout(io.StringIO()):  # the temporary server's URL is of no use
        vis = loopback_visualizer()
    try:
        animate(gait, robot, vis, **kw)
        html = vis.static_html()
    finally:
        close(vis)
    if _EXTERNAL_SCRIPT.search(html):
        raise RuntimeError(
            "meshcat's static HTML references an external script; not self-contained"
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html, encoding="utf-8")
    return path
