"""A studio gait as files to take away: its ``.npz`` (the gait file) and a CSV of its trajectories.

Why both: the ``.npz`` is what ``gaitopt show``, ``Gait.load`` and libraries read back, exactly;
the CSV is for a spreadsheet or another tool: one row per collocation point, columns ``t`` then
``q:<coordinate>``, ``v:<coordinate>`` and ``u:<actuator>`` (a quaternion base's orientation is
``q:base_qx .. q:base_qw``, Pinocchio's order). The lead may replace the CSV writer with
``gaitopt export``'s once that exists; the columns are the same facts.
"""

from __future__ import annotations

import csv
import io
import tempfile
from pathlib import Path

import numpy as np

from gaitopt.results.gait import Gait


def gait_npz(gait: Gait) -> bytes:
    """The bytes of the gait's own file (:meth:`Gait.save`), as ``Gait.load`` reads it."""
    with tempfile.TemporaryDirectory(prefix="gaitopt-studio-") as tmp:
        return gait.save(Path(tmp) / "gait.npz").read_bytes()


def q_names(gait: Gait) -> list[str]:
    """One name per configuration column: the velocity names, with a quaternion's four."""
    names = list(gait.coordinate_names)
    if gait.q.shape[1] == len(names) + 1:  # a free-flyer: xyz, a quaternion, then the joints
        return [*names[:3], "base_qx", "base_qy", "base_qz", "base_qw", *names[6:]]
    return names


def trajectories_csv(gait: Gait, actuated: list[str]) -> str:
    """The gait's time, q, v and u as CSV text (see the module docstring)."""
    u = np.asarray(gait.u, dtype=float).reshape(len(gait.times), -1)
    u_names = list(actuated[: u.shape[1]])
    u_names += [f"u{i}" for i in range(len(u_names), u.shape[1])]
    header = (
        ["t"]
        + [f"q:{n}" for n in q_names(gait)]
        + [f"v:{n}" for n in gait.coordinate_names]
        + [f"u:{n}" for n in u_names]
    )
    table = np.column_stack([gait.times, gait.q, gait.v, u])
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([repr(float(x)) for x in row] for row in table)
    return out.getvalue()
