"""``gaitopt studio``: the study's tool as a local web app (see :mod:`viz.studio`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from gaitopt import inputs
from gaitopt.cli.common import arg

DEFAULT_PORT = 8765


def register(sub) -> None:
    p = sub.add_parser("studio", help="the interactive gait studio in the browser (local web app)")
    add_arguments(p)
    p.set_defaults(func=run)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on (127.0.0.1)")
    parser.add_argument(
        "--port",
        type=arg(inputs.integer, "--port", inputs.PORTS),
        default=DEFAULT_PORT,
        help=f"port ({DEFAULT_PORT}; 0 = any free port)",
    )
    parser.add_argument(
        "--library", type=Path, help="a gait library file to open in the library tab"
    )
    parser.add_argument(
        "--library-dir",
        type=Path,
        action="append",
        default=[],
        help="a directory whose libraries the page may open (repeatable; default: the --library "
        "file's directory, else the working directory)",
    )
    parser.add_argument(
        "--robot",
        type=Path,
        action="append",
        default=[],
        metavar="ROBOT_TOML",
        help="your robot's robot.toml, offered for solving beside the shipped robots (repeatable)",
    )
    parser.add_argument("--no-browser", action="store_true", help="only print the URL")


def run(args: argparse.Namespace) -> int:
    from viz.studio import serve

    return serve(
        args.host,
        args.port,
        args.library,
        open_browser=not args.no_browser,
        library_dirs=args.library_dir,
        robots=args.robot,
    )
