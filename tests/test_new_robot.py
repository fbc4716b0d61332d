"""A new user's 3D biped, end to end: written into a temporary directory, solved from another
directory (on the default mesh), then shown from a third after its files have moved away.

What is asserted is what a user relies on: the gait file is written (verified or, if not, saying
why), it carries its robot, ``show --html --png`` work with no access to the robot's files, the
figure has a side, a front and a top view, and the summary's plausibility facts agree with
numeric Pinocchio on the gait's own points."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import viz
from gaitopt.results.gait import Gait
from gaitopt.results.gait_robot import gait_robot

sys.path.insert(0, str(Path(__file__).parent))
from new_biped import LIMITS, write_biped  # noqa: E402


def _gaitopt(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "gaitopt.cli", *argv]
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=3000)


@pytest.mark.slow
def test_a_new_3d_biped_solves_and_shows_from_any_directory(tmp_path):
    toml = write_biped(tmp_path / "my_robot")
    work, elsewhere = tmp_path / "work", tmp_path / "elsewhere"
    work.mkdir()
    elsewhere.mkdir()
    solved = _gaitopt(
        "solve", "--robot", str(toml), "--step-length", "0.3", "--step-width", "0.2",
        "--no-refine", "--out", "gait.npz", "--html", "s.html", "--png", "s.png", "--json",
        cwd=work,
    )  # fmt: skip
    # --no-refine keeps this test to one solve (refined, it verified after one round, 24x4, in
    # 97 s at load 4.5 on 2 cores: too long for CI); the gait is still verified and marked
    assert solved.returncode == 0, solved.stderr
    summary = json.loads(solved.stdout)
    assert summary["robot"] == "strider" and summary["success"] is True
    assert summary["verified"] or summary["verified_reasons"]  # verified, or it says why not
    assert (work / "s.png").stat().st_size > 0 and (work / "s.html").stat().st_size > 0
    gait = Gait.load(work / "gait.npz")
    # the per-joint URDF limits held at the points (each actuator by its own)
    limits = np.array(
        [LIMITS[name[:-2]][0] for name in gait.robot_record["description"]["actuated"]]
    )
    assert np.all(np.abs(gait.u) <= limits + 1e-6)
    # the robot's files move away; the gait still shows, from a third directory
    shutil.move(str(toml.parent), str(tmp_path / "moved"))
    shown = _gaitopt(
        "show", str(work / "gait.npz"), "--html", "x.html", "--png", "x.png", cwd=elsewhere
    )
    assert shown.returncode == 0, shown.stderr
    assert (elsewhere / "x.png").stat().st_size > 0
    assert "<html" in (elsewhere / "x.html").read_text()[:3000].lower()
    robot = gait_robot(gait)
    fig = viz.snapshot_figure(gait, robot, n=4)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["side (x-z)", "front (y-z)", "top (x-y)"]
    # the tilt in the summary is at least the tilt at the gait's own points (numeric Pinocchio)
    data = robot.model.createData()
    tilts = []
    for q in gait.q:
        pin.forwardKinematics(robot.model, data, q)
        tilts.append(np.degrees(np.arccos(np.clip(data.oMi[1].rotation[2, 2], -1, 1))))
    assert summary["max_tilt_deg"] == pytest.approx(max(tilts), abs=0.5)
    assert summary["max_tilt_deg"] >= max(tilts) - 1e-9
