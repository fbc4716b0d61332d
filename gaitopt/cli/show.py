"""``gaitopt show``: animate a saved gait in the browser, or write it as a self-contained HTML file
and/or a short MP4 or GIF video (:mod:`viz.video`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gaitopt import inputs
from gaitopt.cli.common import verdict
from gaitopt.model.robot import load_robot
from gaitopt.results.gait import Gait


def register(sub) -> None:
    p = sub.add_parser("show", help="animate a saved gait in the browser")
    p.add_argument("file", type=Path)
    p.add_argument("--html", type=Path, help="write a self-contained HTML file instead")
    p.add_argument(
        "--video", type=Path, help="write a side-view video instead (.mp4 or .gif)", metavar="OUT"
    )
    p.add_argument("--no-browser", action="store_true", help="only print the URL")
    p.set_defaults(func=cmd_show)


def cmd_show(args: argparse.Namespace) -> int:
    if args.html:
        inputs.output_file(args.html, "--html")
    if args.video:
        from viz.video import SUFFIXES

        inputs.output_file(args.video, "--video", allowed=SUFFIXES)
    gait = Gait.load(args.file)
    robot = load_robot(gait.spec.robot, **gait.spec.robot_parameters)
    gait.check_robot(robot, str(args.file))
    print(f"{args.file}: verified {verdict(gait)}", file=sys.stderr)
    if args.video:
        write_video(gait, robot, args.video)
    if args.html or not args.video:
        import viz

        # Serving blocks until Ctrl-C: the meshcat server ends with this process.
        viz.show(gait, robot, html=args.html, open_browser=not args.no_browser, block=not args.html)
    return 0


def write_video(gait: Gait, robot, path: Path) -> None:
    """The walk as a short MP4 or GIF (:func:`viz.video.export_video`), of ``robot``."""
    from viz.video import export_video

    out = export_video(gait, robot, path)
    print(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB)")
