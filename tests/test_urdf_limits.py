"""URDF joint limits are the defaults, robot.toml overrides them, placeholders are named.

The independent facts are the files themselves: the limits written into the test robot's URDF
(tests/new_biped.py), each shipped robot's URDF and robot.toml as parsed by the standard library."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import tomllib

from gaitopt.model.limits import LimitWarning, urdf_limits
from gaitopt.model.robot import load_robot, robots_dir, shipped_robots
from gaitopt.problem.formulation import GaitProblem
from gaitopt.results.gait import Gait, GaitSpec
from gaitopt.solving.solver import GaitSolver

sys.path.insert(0, str(Path(__file__).parent))
from new_biped import LIMITS, URDF, write_biped  # noqa: E402
from synthetic_gaits import posed_gait  # noqa: E402

KINDS = ("hip_roll", "hip_pitch", "knee")
JOINTS = [f"{kind}_{side}" for side in "lr" for kind in KINDS]


def _of(joint: str) -> tuple[float, float, float, float]:
    return LIMITS[joint[:-2]]


@pytest.fixture
def strider(tmp_path):
    return load_robot(write_biped(tmp_path / "strider"))


def test_the_urdf_limits_are_the_defaults(strider):
    np.testing.assert_array_equal(strider.torque_limits, [_of(j)[0] for j in JOINTS])
    _, v_hi = strider.velocity_bounds()
    for joint in JOINTS:
        assert v_hi[strider.index(joint)] == _of(joint)[1]
    assert v_hi[strider.index("base_x")] == 10.0  # the base: Bounds' default
    lo, hi = strider.position_bounds()
    for joint in JOINTS:
        i = strider.config_index(joint)
        assert (lo[i], hi[i]) == _of(joint)[2:]
    assert np.all(np.isinf(lo[:7])) and np.all(np.isinf(hi[:7]))  # the free-flyer is free


def test_robot_toml_overrides_them(tmp_path):
    extra = (
        "\n[bounds]\ntorque = 20.0\njoint_velocity = 5.0\n[bounds.position]\nknee_l = [0.1, 2.0]\n"
    )
    robot = load_robot(write_biped(tmp_path / "strider", extra))
    np.testing.assert_array_equal(robot.torque_limits, 20.0)
    _, v_hi = robot.velocity_bounds()
    assert all(v_hi[robot.index(j)] == 5.0 for j in JOINTS)
    lo, hi = robot.position_bounds()
    assert (lo[robot.config_index("knee_l")], hi[robot.config_index("knee_l")]) == (0.1, 2.0)
    assert (lo[robot.config_index("knee_r")], hi[robot.config_index("knee_r")]) == (0.0, 2.4)
    # and a spec's own override wins over both
    assert robot.velocity_bounds(3.0)[1][robot.index("knee_r")] == 3.0


def test_a_spec_carries_per_joint_torque_limits(strider, tmp_path):
    solver = GaitSolver(GaitProblem(strider))  # not built: spec() only checks the request
    spec = solver.spec(0.2, step_width=0.2)
    assert spec.torque_limit == 60.0 and spec.torque_limits == dict(
        zip(JOINTS, (_of(j)[0] for j in JOINTS), strict=True)
    )
    np.testing.assert_array_equal(spec.torque_limits_of(JOINTS), strider.torque_limits)
    uniform = solver.spec(0.2, step_width=0.2, torque_limit=25.0)  # --torque-limit: every joint
    assert uniform.torque_limits == {} and np.all(uniform.torque_limits_of(JOINTS) == 25.0)
    assert GaitSpec.from_dict(spec.to_dict()) == spec
    assert "torque_limits" not in uniform.to_dict()  # uniform specs keep their old keys
    compass = GaitSolver(GaitProblem("compass")).spec(0.5)
    assert compass.torque_limits == {} and compass.torque_limit == 50.0


def _limit_elements(xml: str) -> dict[str, dict[str, float]]:
    out = {}
    for joint in ET.fromstring(xml).findall("joint"):
        limit = joint.find("limit")
        if limit is not None and joint.get("type") in ("revolute", "prismatic", "continuous"):
            out[joint.get("name")] = {k: float(v) for k, v in limit.attrib.items()}
    return out


@pytest.mark.parametrize("name", shipped_robots())
def test_shipped_robots_keep_the_bounds_their_robot_toml_gives(name):
    """Every shipped robot.toml sets torque and joint_velocity, and the position of each limited
    joint, so the URDF's limits change nothing (the study's numbers stay as they were)."""
    robot = load_robot(name)
    toml = tomllib.loads((robots_dir() / name / "robot.toml").read_text())["bounds"]
    np.testing.assert_array_equal(robot.torque_limits, toml["torque"])
    _, v_hi = robot.velocity_bounds()
    joints = [n for n in robot.coordinate_names if not n.startswith("base_")]
    assert all(v_hi[robot.index(j)] == toml["joint_velocity"] for j in joints)
    lo, hi = robot.position_bounds()
    for joint, limit in _limit_elements(robot.urdf_xml).items():
        i = robot.config_index(joint)
        assert [lo[i], hi[i]] == toml["position"][joint]
        if name in ("compass", "five_link"):  # their URDFs and robot.tomls agree
            assert [limit["lower"], limit["upper"]] == toml["position"][joint]
            assert (limit["effort"], limit["velocity"]) == (toml["torque"], toml["joint_velocity"])


BOLT_RAW = """name = "bolt_raw"
urdf = "example-robot-data:bolt_description/robots/bolt.urdf"
root_joint = "free-flyer"
feet = ["FL_FOOT", "FR_FOOT"]
hip_frame = "base_link"
actuated = ["FL_HAA", "FL_HFE", "FL_KFE", "FR_HAA", "FR_HFE", "FR_KFE"]
contact = "point"
[symmetry]
swap = [["FL_HAA", "FR_HAA"], ["FL_HFE", "FR_HFE"], ["FL_KFE", "FR_KFE"]]
negate = ["base_y", "base_wx", "base_wz", "FL_HAA", "FR_HAA"]
"""


def test_placeholder_limits_in_effect_are_named_in_one_warning(tmp_path):
    toml = tmp_path / "robot.toml"
    toml.write_text(BOLT_RAW)  # Bolt without the bounds its shipped robot.toml sets
    with pytest.warns(LimitWarning) as caught:
        robot = load_robot(toml)
    (warning,) = caught
    message = str(warning.message)
    assert "\n" not in message and str(toml) in message
    assert "effort 1000 N m" in message and "velocity 1000 rad/s" in message
    assert "range [-10, 10] rad" in message and "more than a turn" in message
    np.testing.assert_array_equal(robot.torque_limits, 1000.0)  # used as given, and named
    with warnings.catch_warnings():
        warnings.simplefilter("error", LimitWarning)
        load_robot("bolt")  # the shipped robot.toml sets them all: nothing to warn about


def test_an_unusable_limit_is_ignored_and_said(tmp_path):
    directory = tmp_path / "strider"
    toml = write_biped(directory)
    (directory / "strider.urdf").write_text(URDF.replace('effort="60.0"', 'effort="0"'))
    assert urdf_limits((directory / "strider.urdf").read_text()).effort.get("knee_l") is None
    with pytest.warns(LimitWarning, match=r"ignored, so the defaults apply: effort 0 of knee_l"):
        robot = load_robot(toml)
    assert robot.torque_limits[JOINTS.index("knee_l")] == 50.0  # Bounds' default


def test_the_command_line_shows_the_warning_as_one_line(tmp_path):
    toml = tmp_path / "robot.toml"
    toml.write_text(BOLT_RAW)
    # refused before any solve (a step the legs cannot reach), after the robot is loaded
    argv = [
        sys.executable,
        "-m",
        "gaitopt.cli",
        "solve",
        "--robot",
        str(toml),
        "--step-length",
        "5",
    ]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 2, done.stderr
    assert lines[0].startswith("gaitopt: warning: robot 'bolt_raw'") and "effort 1000" in lines[0]
    assert lines[1].startswith("gaitopt solve: error: step length 5")


def test_a_gait_file_with_per_joint_limits_round_trips(strider, tmp_path):
    spec = GaitSolver(GaitProblem(strider)).spec(0.2, step_width=0.2)
    points = 3
    gait = posed_gait(strider, spec, np.linspace(0, 0.5, points), np.zeros((points, strider.nq)))
    loaded = Gait.load(gait.save(tmp_path / "g.npz"))
    assert loaded.spec == spec and loaded.spec.torque_limits["knee_r"] == 60.0
    assert dataclasses.asdict(loaded.spec) == dataclasses.asdict(spec)
