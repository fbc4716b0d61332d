"""The walk as a short video (MP4 or GIF): a side-view stick figure, rendered headlessly.

Why a video beside the meshcat HTML: hosted survey platforms (Qualtrics, Prolific-linked forms, ...)
accept video files, not interactive pages. Frames are drawn by matplotlib (Agg, no display) from the
same poses every view uses (:mod:`viz._common`: Hermite interpolation, leg relabelling, numeric
Pinocchio forward kinematics), so the video shows the gait the meshcat animation shows. MP4 is
written with imageio-ffmpeg (H.264, yuv420p, which every browser plays); GIF with imageio's Pillow
writer. Videos are kept small (a few hundred pixels, a few seconds) so a study's renders take
seconds, not minutes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from gaitopt.model.robot import Robot
from gaitopt.results.gait import Gait

from ._common import DEFAULT_RGBA, as_steps, frame_poses, robot_links, walk

SUFFIXES = (".mp4", ".gif")


#: At most this many steps per video: more would shrink the robot in a fixed camera's picture.
MAX_STEPS = 4


def video_steps(gait: Gait | tuple[Gait, ...], max_seconds: float) -> int:
    """How many steps fit in ``max_seconds`` of playback: 2 (the legs swap once) to MAX_STEPS."""
    step_time = as_steps(gait)[0].step_time
    return int(np.clip(max_seconds // max(step_time, 1e-6), 2, MAX_STEPS))


def video_frames(
    gait: Gait | tuple[Gait, ...],
    robot: Robot,
    *,
    steps: int | None = None,
    fps: float = 20.0,
    size: tuple[int, int] = (384, 256),
    max_seconds: float = 6.0,
) -> list[np.ndarray]:
    """RGB frames (``size[1]`` × ``size[0]`` × 3, uint8) of ``steps`` steps seen from the side.

    The camera is fixed over the whole walk (the robot walks across the picture) so that speed and
    stride are visible, as in the study's animations.
    """
    steps = steps or video_steps(gait, max_seconds)
    _, configs, _ = walk(gait, robot, steps=steps, fps=fps)
    links = [(link, link.segments()) for link in robot_links(robot)]
    links = [(link, segs) for link, segs in links if segs]
    poses = frame_poses(robot, configs, [link.frame_id for link, _ in links])
    # world segments per frame: (frames, segments, 2 ends, 3)
    ends = []
    colours = []
    for j, (link, segments) in enumerate(links):
        for a, b in segments:
            pa = poses[:, j] @ np.append(a, 1.0)
            pb = poses[:, j] @ np.append(b, 1.0)
            ends.append(np.stack([pa[:, :3], pb[:, :3]], axis=1))
            colours.append((link.rgba or DEFAULT_RGBA)[:3])
    segs = np.stack(ends, axis=1)
    x, z = segs[..., 0], segs[..., 2]
    width, height = size
    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_axis_off()
    pad = 0.1 * max(np.ptp(x), np.ptp(z), 1e-3)
    x0, x1 = x.min() - pad, x.max() + pad
    z1 = max(z.max(), 0.0) + pad
    z0 = min(z.min(), 0.0) - pad
    # keep the figure's aspect ratio equal without moving the camera between frames
    span_x, span_z = x1 - x0, z1 - z0
    if span_x / span_z < width / height:
        grow = (span_z * width / height - span_x) / 2
        x0, x1 = x0 - grow, x1 + grow
    else:
        z1 = z0 + span_x * height / width
    ax.set_xlim(x0, x1)
    ax.set_ylim(z0, z1)
    ax.axhspan(z0, 0.0, color="0.9", zorder=0)
    ax.axhline(0.0, color="k", linewidth=1.0)
    lines = [ax.plot([], [], color=c, linewidth=3, solid_capstyle="round")[0] for c in colours]
    frames = []
    for i in range(len(configs)):
        for k, line in enumerate(lines):
            line.set_data(x[i, k], z[i, k])
        canvas.draw()
        frames.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
    return frames


def export_video(
    gait: Gait | tuple[Gait, ...], robot: Robot, path: str | Path, *, fps: float = 20.0, **kw
) -> Path:
    """Write the walk to ``path`` (.mp4 or .gif); ``kw`` → :func:`video_frames`."""
    import imageio.v2 as imageio

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(f"video path must end in .mp4 or .gif, got {path}")
    frames = video_frames(gait, robot, fps=fps, **kw)
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".mp4":
        writer = imageio.get_writer(
            path, fps=fps, codec="libx264", pixelformat="yuv420p", macro_block_size=16
        )
        try:
            for frame in frames:
                writer.append_data(frame)
        finally:
            writer.close()
    else:
        imageio.mimsave(path, frames, duration=1000.0 / fps, loop=0)
    return path
