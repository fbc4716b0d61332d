"""``gaitopt robots``: the shipped robots, one line each."""

from __future__ import annotations

import argparse

from gaitopt.model.robot import load_robot, shipped_robots


def register(sub) -> None:
    p = sub.add_parser("robots", help="list the shipped robots")
    p.set_defaults(func=cmd_robots)


def cmd_robots(args: argparse.Namespace) -> int:
    for name in shipped_robots():
        robot = load_robot(name)
        print(f"{name:<12} {robot.description.summary}")
    return 0
