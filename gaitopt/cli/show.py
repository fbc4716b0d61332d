"""``gaitopt show``: animate a saved gait in the browser, or write it as HTML, a snapshot figure
and/or a short MP4 or GIF video (:mod:`viz.video`).

The robot comes from the gait file itself (its embedded copy), so a gait of any robot shows from
any directory; ``--robot PATH`` points to a ``robot.toml`` instead (for older files of robots that
are not shipped). A step of a turning stride (``turn.A.npz``) is drawn with its partner
(``turn.B.npz``) when that file is beside it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gaitopt import inputs
from gaitopt.cli.common import verdict
from gaitopt.results.gait import Gait


def register(sub) -> None:
    p = sub.add_parser("show", help="animate a saved gait in the browser")
    p.add_argument("file", type=Path)
    p.add_argument("--html", type=Path, help="write a self-contained HTML file instead")
    p.add_argument("--png", type=Path, help="write the snapshot figure (PNG or SVG) instead")
    p.add_argument(
        "--robot",
        default=None,
        metavar="PATH",
        help="the robot.toml the gait was solved with (default: the copy the file carries)",
    )
    p.add_argument(
        "--video", type=Path, help="write a side-view video instead (.mp4 or .gif)", metavar="OUT"
    )
    p.add_argument("--no-browser", action="store_true", help="only print the URL")
    p.set_defaults(func=cmd_show)


def cmd_show(args: argparse.Namespace) -> int:
    from gaitopt.results.gait_robot import gait_robot

    if args.html:
        inputs.output_file(args.html, "--html")
    if args.png:
        inputs.output_file(args.png, "--png", allowed=(".png", ".svg"))
    if args.video:
        from viz.video import SUFFIXES

        inputs.output_file(args.video, "--video", allowed=SUFFIXES)
    gait = Gait.load(args.file)
    robot = gait_robot(gait, args.robot, where=str(args.file))  # one line if it cannot be found
    gait.check_robot(robot, str(args.file))
    steps = stride_steps(gait, args.file)
    print(f"{args.file}: verified {verdict(gait)}", file=sys.stderr)
    if args.video:
        write_video(steps, robot, args.video)
    if args.html or args.png:
        write_views(steps, robot, args.html, args.png)
    if args.html or args.png or args.video:
        return 0
    import viz

    # Serving blocks until Ctrl-C: the meshcat server ends with this process.
    viz.show(steps, robot, open_browser=not args.no_browser, block=True)
    return 0


def stride_steps(gait: Gait, path: Path) -> Gait | tuple[Gait, Gait]:
    """``gait``, or its stride's two steps (A, B) when it is a turning step whose partner file
    (``X.A.npz`` beside ``X.B.npz``) is there; a turning step alone is drawn once."""
    label = (gait.solver_stats.get("stride") or {}).get("step")
    name = path.name
    if not gait.spec.turning or label not in ("A", "B") or f".{label}." not in name:
        return gait
    other = "B" if label == "A" else "A"
    partner_path = path.with_name(name.replace(f".{label}.", f".{other}.", 1))
    if not partner_path.is_file():
        print(f"{path}: its stride's other step {partner_path} is missing; one step shown")
        return gait
    partner = Gait.load(partner_path)
    return (gait, partner) if label == "A" else (partner, gait)


def write_views(gaits, robot, html: Path | None, png: Path | None) -> None:
    """The animation and the snapshot figure of a gait or a stride's steps (A, B)."""
    import viz

    if html:
        viz.export_html(gaits, robot, html)
    if png:
        viz.snapshot_figure(gaits, robot, path=png)


def write_video(gaits, robot, path: Path) -> None:
    """The walk (a gait or a stride's steps) as a short MP4 or GIF
    (:func:`viz.video.export_video`), of ``robot``."""
    from viz.video import export_video

    out = export_video(gaits, robot, path)
    print(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB)")
