"""A gait file carries its robot: views and metrics of a robot outside ``robots/`` work anywhere.

The robot here is the compass copied to a temporary directory under another name, so nothing can
find it by name; the gait is the closed-form compass step of ``synthetic_gaits`` (its drawn legs
are checked against the closed form in tests/test_viz.py)."""

from __future__ import annotations

import dataclasses
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

import viz
from gaitopt.cli import main
from gaitopt.library.store import Library
from gaitopt.model.robot import RobotError, load_robot, robots_dir, urdf_checksum
from gaitopt.results.gait import Gait
from gaitopt.results.gait_robot import gait_robot
from gaitopt.results.metrics import gait_metrics

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_gaits import STEP_TIME, compass_feet, compass_gait  # noqa: E402


def _own_robot(directory: Path, name: str = "my_compass") -> Path:
    """The compass's files under ``directory`` as robot ``name``: its robot.toml's path."""
    directory.mkdir(parents=True)
    for item in (robots_dir() / "compass").iterdir():
        shutil.copy(item, directory / item.name)
    toml = directory / "robot.toml"
    toml.write_text(toml.read_text().replace('name = "compass"', f'name = "{name}"'))
    return toml


@pytest.fixture
def own(tmp_path):
    """(gait file of a robot that is then deleted, the robot as it was, its robot.toml's copy)."""
    toml = _own_robot(tmp_path / "robots" / "mine")
    robot = load_robot(toml)
    gait = compass_gait()
    gait = dataclasses.replace(
        gait, spec=dataclasses.replace(gait.spec, robot=robot.name), robot_record=robot.record
    )
    (tmp_path / "out").mkdir()
    path = gait.save(tmp_path / "out" / "step.gait.npz")
    kept = tmp_path / "kept"
    shutil.copytree(toml.parent, kept)
    shutil.rmtree(toml.parent)  # the robot is gone: only the file's copy remains
    return path, robot, kept / "robot.toml"


def test_a_gait_file_carries_the_robot_it_was_solved_with(own):
    path, robot, _ = own
    gait = Gait.load(path)
    record = gait.robot_record
    assert record["urdf_sha256"] == urdf_checksum(record["urdf"]) == urdf_checksum(robot.urdf_xml)
    rebuilt = gait_robot(gait)
    assert rebuilt.name == "my_compass" and rebuilt.coordinate_names == robot.coordinate_names
    q = gait.q[5]
    np.testing.assert_allclose(rebuilt.symmetry, robot.symmetry)
    assert rebuilt.total_mass == pytest.approx(robot.total_mass)
    # the same kinematics as the robot solved with: the closed-form hip and feet of the step
    from viz._common import frame_positions

    t = gait.times[5]
    hip, foot_a, foot_b = (p[0] for p in compass_feet(np.array([t])))
    pos = frame_positions(rebuilt, q, ["hip", "foot_a", "foot_b"])
    for frame, expected in (("hip", hip), ("foot_a", foot_a), ("foot_b", foot_b)):
        np.testing.assert_allclose(pos[frame][0, [0, 2]], expected, atol=1e-12)
    assert gait_metrics(gait, rebuilt) == gait_metrics(gait, robot)


def test_views_of_a_robot_outside_robots_work_from_any_directory(own, tmp_path, monkeypatch):
    path, _, _ = own
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert main(["show", str(path), "--png", "x.png", "--html", "x.html"]) == 0
    assert (elsewhere / "x.png").stat().st_size > 0
    assert "<html" in (elsewhere / "x.html").read_text()[:2000].lower()
    fig = viz.snapshot_figure(Gait.load(path), gait_robot(Gait.load(path)), n=3)
    (ax,) = fig.axes  # a planar robot keeps its side view
    assert "my_compass" in ax.get_title()


def test_a_library_measures_a_gait_by_its_own_robot(own, tmp_path):
    path, robot, _ = own
    gait = Gait.load(path)
    with Library(tmp_path / "lib.sqlite", create=True) as library:
        gait_id = library.add(gait)  # no robot given, none findable by name: the copy is used
        entry = library.get(gait_id)
        assert entry.metrics == pytest.approx(gait_metrics(gait, robot), nan_ok=True)
        assert entry.gait().robot_record["urdf_sha256"] == robot.record["urdf_sha256"]
        # what palettes, style rankings and viewer studies draw with: the entry's own robot
        from gaitopt.styles.ranking import entry_robot
        from viz.video import export_video

        drawn = entry_robot(entry)
        assert drawn.name == "my_compass" and drawn.urdf_xml == robot.urdf_xml
        video = export_video(entry.gait(), drawn, tmp_path / "walk.gif", size=(96, 64), fps=5)
        assert video.stat().st_size > 0


def _without_copy(path: Path) -> Path:
    """The gait file as gaitopt wrote it before robots were embedded."""
    gait = Gait.load(path)
    return dataclasses.replace(gait, robot_record=None).save(path.with_name("old.gait.npz"))


def test_an_old_file_of_an_unknown_robot_says_how_to_point_to_it(own, capsys):
    path, _, kept = own
    old = _without_copy(path)
    assert main(["show", str(old), "--png", str(old.with_suffix(".png"))]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(old) in err and "'my_compass'" in err and "--robot PATH" in err
    assert not old.with_suffix(".png").exists()
    # pointed to, it shows
    assert (
        main(["show", str(old), "--robot", str(kept), "--png", str(old.with_suffix(".png"))]) == 0
    )
    assert old.with_suffix(".png").stat().st_size > 0


def test_an_old_file_of_a_shipped_robot_still_shows(tmp_path):
    old = dataclasses.replace(compass_gait(), robot_record=None).save(tmp_path / "c.gait.npz")
    assert Gait.load(old).robot_record is None
    assert main(["show", str(old), "--png", str(tmp_path / "c.png")]) == 0
    assert gait_robot(Gait.load(old)).urdf_xml == load_robot("compass").urdf_xml


def test_a_damaged_copy_or_another_robot_is_one_line_naming_the_file(own, capsys, tmp_path):
    path, _, kept = own
    gait = Gait.load(path)
    record = dict(gait.robot_record, urdf=gait.robot_record["urdf"].replace("5.0", "6.0"))
    damaged = dataclasses.replace(gait, robot_record=record).save(tmp_path / "damaged.gait.npz")
    assert main(["show", str(damaged), "--png", str(tmp_path / "d.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(damaged) in err and "checksum" in err
    assert "--robot PATH" in err
    # a robot.toml that renders another URDF (a heavier leg) is refused, naming both files
    toml = kept.read_text().replace("leg_mass = 5.0", "leg_mass = 7.0")
    kept.write_text(toml)
    assert main(["show", str(path), "--robot", str(kept), "--png", str(tmp_path / "o.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(kept) in err and str(path) in err
    assert "differs" in err and not (tmp_path / "o.png").exists()
    with pytest.raises(RobotError, match="damaged"):
        gait_robot(Gait.load(damaged))


def test_a_description_changed_in_memory_is_not_carried_as_its_file(tmp_path):
    robot = load_robot("compass")
    assert "description" in robot.record
    from gaitopt.model.robot import Robot

    changed = Robot(dataclasses.replace(robot.description, armature={"hip_b": 0.01}))
    assert "description" not in changed.record  # its robot.toml says otherwise
    gait = dataclasses.replace(compass_gait(), robot_record=changed.record)
    with pytest.raises(RobotError, match="no complete copy"):
        gait_robot(gait)
    assert gait_robot(gait, changed) is changed  # a robot handed in is used as it is


def test_the_copy_is_rebuilt_once_per_robot(own):
    path, _, _ = own
    a, b = Gait.load(path), Gait.load(path)
    assert gait_robot(a) is gait_robot(b)
    assert a.step_time == pytest.approx(STEP_TIME)
