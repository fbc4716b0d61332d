"""The robot a gait was solved with, found from the gait itself: what views and metrics draw on.

Why here and not by name: a robot outside ``robots/`` (a user's ``robot.toml`` anywhere on disk)
has a name that :func:`gaitopt.model.robot.load_robot` cannot resolve, so a view that reloads by
name fails for exactly the robots users bring. A gait carries its robot instead
(:attr:`Gait.robot_record`, see :attr:`gaitopt.model.robot.Robot.record`): the description and the
rendered URDF with its checksum. The order, most specific first:

1. a :class:`~gaitopt.model.robot.Robot` handed in is used as it is;
2. a ``robot.toml`` path (``--robot PATH``) is loaded with the gait's parameters, and must render
   the URDF the gait was solved with when the gait records one (else: one line saying so);
3. the gait's own copy, rebuilt without reading any file (meshes aside), checksum checked;
4. a gait file from before robots were embedded: the shipped robot of that name.
"""

from __future__ import annotations

import json
import os
from collections import OrderedDict
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from gaitopt.model.robot import Robot
    from gaitopt.results.gait import Gait

#: Robots rebuilt from gaits' copies, by their copy (a library's gaits share a handful).
_REBUILT: OrderedDict[str, Robot] = OrderedDict()
_KEEP = 16


def gait_robot(
    gait: Gait, robot: Robot | str | os.PathLike | None = None, where: str | None = None
) -> Robot:
    """The robot to draw or measure ``gait`` with (see the module docstring for the order).

    ``where`` names the gait in messages (e.g. its file). Raises
    :class:`~gaitopt.model.robot.RobotError` with one line saying what is wrong and how to point
    to the robot."""
    from gaitopt.model.robot import (
        POINT_TO_ROBOT,
        Robot,
        RobotError,
        load_robot,
        shipped_robots,
        urdf_checksum,
    )

    where = where or f"the gait of robot {gait.spec.robot!r}"
    if isinstance(robot, Robot):
        return robot
    record = gait.robot_record
    if robot is not None:
        loaded = load_robot(robot, **gait.spec.robot_parameters)
        expected = (record or {}).get("urdf_sha256")
        if expected and urdf_checksum(loaded.urdf_xml) != expected:
            raise RobotError(
                f"{robot} renders a URDF that differs from the one {where} was solved with "
                "(checksums differ): point --robot to the robot.toml it was solved with, or "
                "leave --robot out to use the copy the file carries"
            )
        return loaded
    if record is not None:
        key = json.dumps(record, sort_keys=True, default=str)
        if key not in _REBUILT:
            _REBUILT[key] = Robot.from_record(record, where)
            while len(_REBUILT) > _KEEP:
                _REBUILT.popitem(last=False)
        _REBUILT.move_to_end(key)
        return _REBUILT[key]
    if gait.spec.robot not in shipped_robots():
        raise RobotError(
            f"{where} was solved with robot {gait.spec.robot!r}, which is not shipped, and the "
            f"file carries no copy of it (written before gaitopt embedded robots): {POINT_TO_ROBOT}"
        )
    return load_robot(gait.spec.robot, **gait.spec.robot_parameters)
