"""A studio gait as files to take away: its ``.npz`` (the gait file) and a CSV of its trajectories.

Why both: the ``.npz`` is what ``gaitopt show``, ``Gait.load`` and libraries read back, exactly;
the CSV is for a spreadsheet or another tool. It is ``gaitopt export --format csv``'s table
(:mod:`gaitopt.results.export`: time, q, v, a, u, the stance foot's force and both feet's
positions, columns ``name [unit]`` by the robot's coordinates, at the collocation points and on a
uniform grid), so a download from the page and an export from the command line are one format.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from gaitopt.model.robot import Robot
from gaitopt.results.export import prepare
from gaitopt.results.gait import Gait


def gait_npz(gait: Gait) -> bytes:
    """The bytes of the gait's own file (:meth:`Gait.save`), as ``Gait.load`` reads it."""
    with tempfile.TemporaryDirectory(prefix="gaitopt-studio-") as tmp:
        return gait.save(Path(tmp) / "gait.npz").read_bytes()


def trajectories_csv(gait: Gait, robot: Robot) -> str:
    """The gait's trajectories as CSV text: ``gaitopt export``'s table (see the module doc)."""
    return prepare(gait, robot).table().to_csv(index=False)
