"""What every view of a gait needs: the robot's links as drawable parts, and the walk as poses.

Why one module: the meshcat animation, the snapshot figure and the tests must agree on what "the
robot at time t of step k" means (the same interpolation, the same leg relabelling, the same
forward kinematics), so it is computed in one place.

The URDF is read with yourdfpy (visual geometry, materials, the link tree); poses come from numeric
Pinocchio forward kinematics of the frames Pinocchio made from the same URDF's links.
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import yourdfpy
from scipy.interpolate import CubicHermiteSpline

from gaitopt.model.robot import ROOT_JOINTS, Robot
from gaitopt.results.gait import Gait

#: Colour of links whose URDF gives none (RGBA).
DEFAULT_RGBA = (0.55, 0.57, 0.62, 1.0)


@dataclass(frozen=True)
class Visual:
    """One URDF visual, in its link's frame.

    ``size``: box (x, y, z) lengths; cylinder (radius, length); sphere (radius,); mesh scale (3,).
    """

    kind: str  # "box", "cylinder", "sphere" or "mesh"
    size: tuple[float, ...]
    origin: np.ndarray  # 4×4 pose in the link frame
    rgba: tuple[float, float, float, float] | None
    filename: str | None = None


@dataclass(frozen=True)
class Link:
    """A URDF link: its Pinocchio frame, visuals, and where its child joints sit (link frame)."""

    name: str
    frame_id: int
    visuals: tuple[Visual, ...]
    children: tuple[np.ndarray, ...]  # xyz of each child joint's origin, in this link's frame
    parent: str | None

    @property
    def rgba(self) -> tuple[float, float, float, float] | None:
        """The first visual's colour (used for the link's lines and default look)."""
        for visual in self.visuals:
            if visual.rgba is not None:
                return visual.rgba
        return None

    def segments(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The link as line segments in its own frame: what a stick figure draws.

        Bones to child joints when there are any of non-zero length (a leg: hip to foot); otherwise
        the long axis of its box or cylinder visuals (a torso drawn as its box's axis).
        """
        zero = np.zeros(3)
        bones = [(zero, c) for c in self.children if np.linalg.norm(c) > 1e-9]
        if bones:
            return bones
        axes = []
        for visual in self.visuals:
            if visual.kind == "cylinder":
                half = np.array([0.0, 0.0, visual.size[1] / 2])
            elif visual.kind == "box":
                i = int(np.argmax(visual.size))
                half = np.zeros(3)
                half[i] = visual.size[i] / 2
            else:
                continue
            rot, pos = visual.origin[:3, :3], visual.origin[:3, 3]
            axes.append((pos - rot @ half, pos + rot @ half))
        return axes


def _rgba(material: yourdfpy.Material | None, materials: dict[str, yourdfpy.Material]) -> tuple:
    if material is None:
        return None
    if material.color is None and material.name in materials:
        material = materials[material.name]
    if material.color is None:
        return None
    return tuple(float(c) for c in material.color.rgba)


def robot_links(robot: Robot) -> list[Link]:
    """The robot's URDF links (parsed from ``robot.urdf_xml`` by yourdfpy), with Pinocchio frames.

    Links Pinocchio does not know as body frames are skipped (none in a valid model).
    """
    urdf = yourdfpy.URDF.load(
        io.StringIO(robot.urdf_xml),
        build_scene_graph=False,
        load_meshes=False,
        load_collision_meshes=False,
    )
    materials = {m.name: m for m in urdf.robot.materials if m.name}
    mesh_dir = str(Path(robot.description.urdf).parent)
    children: dict[str, list[np.ndarray]] = {}
    parent: dict[str, str] = {}
    for joint in urdf.robot.joints:
        origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
        children.setdefault(joint.parent, []).append(origin[:3, 3].copy())
        parent[joint.child] = joint.parent
    links = []
    for link in urdf.robot.links:
        if not robot.model.existFrame(link.name, pin.FrameType.BODY):
            continue
        visuals = []
        for v in link.visuals:
            origin = np.eye(4) if v.origin is None else np.asarray(v.origin, dtype=float)
            rgba = _rgba(v.material, materials)
            g = v.geometry
            if g.box is not None:
                visuals.append(Visual("box", tuple(map(float, g.box.size)), origin, rgba))
            elif g.cylinder is not None:
                size = (float(g.cylinder.radius), float(g.cylinder.length))
                visuals.append(Visual("cylinder", size, origin, rgba))
            elif g.sphere is not None:
                visuals.append(Visual("sphere", (float(g.sphere.radius),), origin, rgba))
            elif g.mesh is not None:
                scale = g.mesh.scale if g.mesh.scale is not None else 1.0
                scale = tuple(float(s) for s in np.broadcast_to(scale, (3,)))
                fname = yourdfpy.filename_handler_magic(g.mesh.filename, dir=mesh_dir)
                visuals.append(Visual("mesh", scale, origin, rgba, fname))
        links.append(
            Link(
                name=link.name,
                frame_id=robot.model.getFrameId(link.name, pin.FrameType.BODY),
                visuals=tuple(visuals),
                children=tuple(children.get(link.name, ())),
                parent=parent.get(link.name),
            )
        )
    return links


def is_base(robot: Robot, coordinate: str) -> bool:
    """Whether a coordinate belongs to the root joint (metres/rad of the base, not a joint)."""
    return coordinate in ROOT_JOINTS[robot.description.root_joint] or coordinate.startswith("base_")


# --- the walk ------------------------------------------------------------------------------------
def interpolator(gait: Gait, robot: Robot | None = None) -> Callable[[np.ndarray], np.ndarray]:
    """q(t) within one step: cubic Hermite through the gait's points using its velocities.

    Why Hermite and not linear: a collocation gait has few points per step, and a straight line
    between them lets a pinned stance foot visibly slide; q and v together fix a cubic per interval.
    A quaternion base needs the robot (geodesics): the one given, else the gait's own.
    """
    times = np.asarray(gait.times, dtype=float)
    q, v = np.asarray(gait.q, dtype=float), np.asarray(gait.v, dtype=float)
    keep = np.concatenate(([True], np.diff(times) > 1e-12))  # transcriptions may repeat knots
    times, q, v = times[keep], q[keep], v[keep]
    if q.shape[1] != v.shape[1]:  # a quaternion base: geodesics between points, on the manifold
        from gaitopt.results.gait_robot import gait_robot
        from gaitopt.results.metrics import resample_q

        robot = gait_robot(gait, robot)
        t0, t1 = times[0], times[-1]
        return lambda t: resample_q(robot, times, q, np.clip(np.atleast_1d(t), t0, t1))
    spline = CubicHermiteSpline(times, q, v, axis=0)
    t0, t1 = times[0], times[-1]
    return lambda t: spline(np.clip(np.asarray(t, dtype=float), t0, t1))


def relabel(
    robot: Robot,
    q: np.ndarray,
    k: int,
    step_length: float,
    step_width: float = 0.0,
    turning: float = 0.0,
) -> np.ndarray:
    """The configurations of step ``k``: legs relabelled k times (S^k q), k step lengths ahead.

    Why: a gait is one step with leg a in stance; the next step is the same motion with the legs'
    roles swapped (the symmetry S), starting where the previous one ended. With ``turning`` ψ
    (a stride's steps, see :mod:`gaitopt.solving.stride`) step j's frame is also turned by
    ψ (−ψ in a mirrored step's own frame) about the foot it lands on.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if turning:
        out = q.copy()
        for j in reversed(range(k)):  # step k's frame -> step k-1's -> ... -> step 0's
            heading = turning if j % 2 == 0 else -turning
            out = np.array(
                [_previous_frame(robot, qi, step_length, step_width, heading) for qi in out]
            )
        return out
    if q.shape[1] != robot.nv or step_width:
        # Step k is the mirror of step k − 1 moved to where that one ended (the inverse of
        # gaitopt.model.configuration.relabel): q ↦ S_q (q + TL e_x + W e_y), k times.
        from gaitopt.model.configuration import relabel as start_of_next
        from gaitopt.model.symmetry import configuration_symmetry

        Sq = configuration_symmetry(robot)
        shift = -start_of_next(robot, np.zeros(robot.nq), step_length, step_width)
        out = q.copy()
        for _ in range(k):
            out = (out + shift) @ Sq.T
        return out
    s_k = np.linalg.matrix_power(robot.symmetry, k)
    out = q @ s_k.T
    out[:, robot.forward_index] += k * step_length
    return out


def _previous_frame(robot: Robot, q: np.ndarray, step_length, step_width, heading) -> np.ndarray:
    """A step's configuration seen from the previous step's frame: the inverse of
    :func:`gaitopt.model.configuration.relabel` with a heading (un-mirror, then undo the turn
    about the landing point (TL, −W): the base pose M becomes Z M, Z = (Rz(ψ), pivot))."""
    from gaitopt.model.configuration import turn
    from gaitopt.model.symmetry import configuration_symmetry

    seen = configuration_symmetry(robot) @ q  # the mirror is an involution
    c, s = np.cos(heading), np.sin(heading)
    px, py = step_length, -step_width
    # turn() maps M to Z'^-1 M; Z' = Z^-1 = (Rz(-ψ), -Rz(-ψ) pivot) gives Z M
    return turn(robot, seen, -heading, (-(c * px + s * py), -(-s * px + c * py)))


def as_steps(gait) -> tuple[Gait, ...]:
    """What a view walks in turn: a gait (the same step, relabelled at each step), a
    :class:`~gaitopt.results.stride.Stride` or a stride's steps (A, B). A turning step without its
    partner is no periodic walk: it is drawn once (see :func:`walk`)."""
    if isinstance(gait, Gait):
        return (gait,)
    steps = tuple(getattr(gait, "steps", gait))
    if not steps or not all(isinstance(g, Gait) for g in steps):
        raise TypeError(f"a view needs a Gait, a Stride or a stride's steps, got {gait!r}")
    return steps


def walk(
    gait: Gait | tuple[Gait, ...], robot: Robot, steps: int = 4, fps: float = 30.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Uniform samples of ``steps`` consecutive steps: (times, Q (N×nq), step index (N,)).

    Each step is sampled on its own uniform grid that includes both ends; the shared instant between
    two steps appears once (from the later step), so times are strictly increasing. A stride's
    steps (``(A, B)``, see :func:`as_steps`) alternate, each turning the walk by its ``turning``.
    """
    if steps < 1:
        raise ValueError(f"steps must be at least 1, got {steps}")
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    cycle = as_steps(gait)
    first = cycle[0].spec
    if first.turning and len(cycle) == 1:
        steps = 1  # one step of a stride does not repeat by itself
    samples = []
    for g in cycle:
        t0, period = float(g.times[0]), float(g.times[-1] - g.times[0])
        local = np.linspace(t0, t0 + period, max(2, int(np.ceil(period * fps))) + 1)
        samples.append((local - t0, interpolator(g, robot)(local)))
    times, configs, index = [], [], []
    offset = 0.0
    for k in range(steps):
        local, q_step = samples[k % len(cycle)]
        sl = slice(None) if k == steps - 1 else slice(0, -1)
        times.append(offset + local[sl])
        offset += float(local[-1])
        q_k = relabel(robot, q_step[sl], k, first.step_length, first.step_width, first.turning)
        configs.append(q_k)
        index.append(np.full(len(local[sl]), k))
    return np.concatenate(times), np.vstack(configs), np.concatenate(index)


def frame_poses(robot: Robot, configs: np.ndarray, frame_ids: list[int]) -> np.ndarray:
    """World poses (N × F × 4 × 4) of Pinocchio frames at each configuration (numeric FK)."""
    model = robot.model
    data = model.createData()
    configs = np.atleast_2d(configs)
    out = np.empty((len(configs), len(frame_ids), 4, 4))
    for i, q in enumerate(configs):
        pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
        for j, fid in enumerate(frame_ids):
            out[i, j] = data.oMf[fid].homogeneous
    return out


def frame_positions(robot: Robot, configs: np.ndarray, frames: list[str]) -> dict[str, np.ndarray]:
    """World positions (N × 3) of named frames at each configuration."""
    ids = [robot.model.getFrameId(name) for name in frames]
    for name, fid in zip(frames, ids, strict=True):
        if fid >= robot.model.nframes:
            raise ValueError(f"robot {robot.name!r} has no frame {name!r}")
    poses = frame_poses(robot, configs, ids)
    return {name: poses[:, j, :3, 3] for j, name in enumerate(frames)}


def robot_scale(robot: Robot, q: np.ndarray) -> float:
    """A length to size default shapes by: the hip's distance to the farther foot at ``q``."""
    d = robot.description
    pos = frame_positions(robot, q, [d.hip_frame, *d.feet])
    scale = max(float(np.linalg.norm(pos[d.hip_frame] - pos[f])) for f in d.feet)
    if not np.isfinite(scale) or scale < 1e-6:
        warnings.warn("robot has zero leg length; using 1 m for default shapes", stacklevel=2)
        return 1.0
    return scale
