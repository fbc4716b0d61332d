"""Nonsense robots are refused before any solve (issue 25): every ``robot.toml`` key is checked
against one declaration, URDF mistakes are named in one line, and the mirror map is checked on
the robot's geometry, so a wrong joint sign is caught and named.

Each case is a copy of a shipped robot with one change; ``no_solve`` fails a test whose input
reaches the solver. The independent fact for the mirror map is Pinocchio's forward kinematics:
a right map carries the stance foot at the mirrored configuration onto the reflection of the
swing foot at the original one.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from cli_runner import run

from gaitopt.model.robot import RobotError, load_robot, robots_dir, shipped_robots
from gaitopt.model.symmetry import REFLECTION, configuration_symmetry


def robot_copy(tmp_path: Path, name: str, old: str = "", new: str = "") -> Path:
    """A shipped robot's files in ``tmp_path`` with ``old`` replaced by ``new`` in robot.toml."""
    source = robots_dir() / name
    for file in source.iterdir():
        if file.is_file():
            shutil.copy(file, tmp_path)
    toml = tmp_path / "robot.toml"
    text = toml.read_text()
    if old:
        assert old in text, old
        toml.write_text(text.replace(old, new))
    if name == "core_biped_passive":  # its URDF is the core_biped's, one folder up
        shutil.copy(robots_dir() / "core_biped" / "core_biped.urdf.xacro", tmp_path)
        toml.write_text(toml.read_text().replace("../core_biped/", ""))
    return toml


def refused(toml: Path, *words: str) -> str:
    code, out, err = run(["solve", "--robot", str(toml)])
    assert code == 2, (code, out, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    for word in words:
        assert word in err, err
    return err


COMPASS_CASES = {
    "feet given twice": (
        'feet = ["foot_a", "foot_b"]', 'feet = ["foot_a", "foot_a"]',
        ("robot.toml: feet names 'foot_a' twice",)),
    "an actuator listed twice": (
        'actuated = ["hip_b"]', 'actuated = ["hip_b", "hip_b"]',
        ("robot.toml: actuated names 'hip_b' twice",)),
    "a joint swapped with itself": (
        'swap = [["hip_a", "hip_b"]]', 'swap = [["hip_a", "hip_a"]]',
        ("symmetry.swap swaps 'hip_a' with itself",)),
    "an empty swap list": (
        'swap = [["hip_a", "hip_b"]]', "swap = []", ("[symmetry] swap is empty",)),
    "a number as a string": (
        "torque = 50.0 ", 'torque = "50" ', ("bounds.torque must be a number, not text",)),
    "an unknown parameter": (
        "leg_mass = 5.0", "leg_mass = 5.0\nleg_lenght = 1.0",
        ("[parameters] leg_lenght is not an argument of compass.urdf.xacro",
         "did you mean leg_length?")),
    "a misspelt key": (
        "swing_clearance = false", "swing_clearence = true",
        ("unknown key swing_clearence (did you mean swing_clearance?)",)),
    "a misspelt bound": (
        "friction = 0.7", "fricton = 0.7", ("unknown key bounds.fricton (did you mean friction?)",)),
    "no actuators": ('actuated = ["hip_b"]', "actuated = []", ("actuated must name at least 1",)),
    "point contact on a planar robot": (
        'contact = "planar"', 'contact = "point"', ('contact = "point" needs a 3D root joint',)),
    "a velocity limit of 1e-300": (
        "joint_velocity = 10.0", "joint_velocity = 1e-300",
        ("bounds.joint_velocity must be between 1e-09 and",)),
    "a friction of 1e300": (
        "friction = 0.7", "friction = 1e300", ("bounds.friction must be between 1e-09 and 1000",)),
    "a negative armature": (
        "# armature = 0.05", "armature = -0.05", ("robot.toml: armature must be >= 0",)),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(COMPASS_CASES))
def test_nonsense_in_robot_toml_is_one_line_before_any_solve(case, tmp_path, no_solve):
    old, new, words = COMPASS_CASES[case]
    refused(robot_copy(tmp_path, "compass", old, new), *words)


def test_the_unchanged_copy_reaches_the_solver(tmp_path, no_solve):
    """The control: the cases above fail by their one change, not by the copying."""
    assert run(["solve", "--robot", str(robot_copy(tmp_path, "compass"))])[0] == "solve"


def test_a_robot_toml_that_is_not_utf8_names_its_file(tmp_path, no_solve):
    toml = robot_copy(tmp_path, "compass")
    toml.write_bytes(toml.read_bytes() + b"# caf\xe9\n")
    refused(toml, str(toml), "not UTF-8 text")


# --- the mirror map -------------------------------------------------------------------------------
def foot_mirror_error(robot, S: np.ndarray, samples: int = 5) -> float:
    """How far the stance foot at the mirrored configuration is from the reflection of the swing
    foot at the configuration (m), over a few random configurations: Pinocchio's kinematics."""
    model, data = robot.model, robot.model.createData()
    a, b = (model.getFrameId(f) for f in robot.description.feet)
    Sq = configuration_symmetry(robot, S)
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(samples):
        q = pin.integrate(model, pin.neutral(model), rng.uniform(-0.5, 0.5, model.nv))
        pin.framesForwardKinematics(model, data, q)
        swing = REFLECTION @ data.oMf[b].translation
        pin.framesForwardKinematics(model, data, Sq @ q)
        worst = max(worst, float(np.linalg.norm(data.oMf[a].translation - swing)))
    return worst


@pytest.mark.parametrize("name", shipped_robots())
def test_the_shipped_mirror_maps_mirror_the_feet(name):
    robot = load_robot(name)
    assert foot_mirror_error(robot, robot.symmetry) < 1e-9


MIRROR_CASES = {
    "bolt without its abduction signs": (
        "bolt",
        'negate = ["base_y", "base_wx", "base_wz", "FL_HAA", "FR_HAA"]',
        'negate = ["base_y", "base_wx", "base_wz"]',
        "FL_HAA and FR_HAA",
        "add them",
    ),
    "core_biped without its hip-roll signs": (
        "core_biped",
        'negate = ["base_y", "base_wx", "base_wz", "hip_roll_l", "hip_roll_r", "core_roll"]',
        'negate = ["base_y", "base_wx", "base_wz", "core_roll"]',
        "hip_roll_l and hip_roll_r",
        "add them",
    ),
    "five_link with negated knees": (
        "five_link",
        "negate = []",
        'negate = ["knee_a", "knee_b"]',
        "knee_a and knee_b",
        "remove them",
    ),
}


@pytest.mark.parametrize("case", sorted(MIRROR_CASES))
def test_a_wrong_joint_sign_in_the_mirror_map_is_caught_and_named(case, tmp_path, no_solve):
    name, old, new, joints, fix = MIRROR_CASES[case]
    toml = robot_copy(tmp_path, name, old, new)
    with pytest.raises(RobotError) as info:
        load_robot(toml)
    message = str(info.value)
    assert "does not mirror the robot across the walking plane" in message
    assert f"the signs of {joints} look wrong: {fix}" in message
    # the independent fact: with the map as written, the feet are not mirror images
    good = load_robot(name)
    S = good.symmetry.copy()
    for joint in joints.split(" and "):
        S[good.index(joint)] *= -1.0
    assert foot_mirror_error(good, S) > 1e-3
    refused(toml, "the signs of")


def test_a_map_that_forgets_a_pair_is_caught(tmp_path, no_solve):
    """five_link's knees left unswapped: an involution with the right base signs, but the
    mirrored pose bends the wrong knee, so its feet and shanks are nowhere near their images."""
    old = 'swap = [["hip_a", "hip_b"], ["knee_a", "knee_b"]]'
    toml = robot_copy(tmp_path, "five_link", old, 'swap = [["hip_a", "hip_b"]]')
    refused(toml, "does not mirror the robot across the walking plane", "foot_a")


# --- URDF mistakes ----------------------------------------------------------------------------------
LINK = '<link name="{0}"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'  # noqa: E501
JOINT = '<joint name="{0}" type="{3}"><parent link="{1}"/><child link="{2}"/><axis xyz="0 1 0"/>{4}</joint>'  # noqa: E501
LIMIT = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'
URDF_CASES = {
    "a link defined twice": (
        [("hip",), ("leg",), ("leg",)], [("hip_a", "hip", "leg", "revolute", LIMIT)],
        "link 'leg' is defined twice"),
    "an unknown joint type": (
        [("hip",), ("leg",)], [("hip_a", "hip", "leg", "hinge", LIMIT)],
        "joint 'hip_a' has type 'hinge'"),
    "two parents": (
        [("hip",), ("leg",), ("other",)],
        [("hip_a", "hip", "leg", "revolute", LIMIT), ("hip_b", "other", "leg", "revolute", LIMIT)],
        "link 'leg' is the child of joints 'hip_a' and 'hip_b'"),
    "two roots": (
        [("hip",), ("leg",), ("stray",)], [("hip_a", "hip", "leg", "revolute", LIMIT)],
        "it has 2 root links ('hip', 'stray')"),
    "a revolute joint without limits (urdfdom's reason)": (
        [("hip",), ("leg",)], [("hip_a", "hip", "leg", "revolute", "")],
        "Joint [hip_a] is of type REVOLUTE but it does not specify limits"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(URDF_CASES))
def test_urdf_mistakes_are_one_line_naming_the_element_without_urdfdom_noise(
    case, tmp_path, capfd, no_solve
):
    links, joints, words = URDF_CASES[case]
    body = "".join(LINK.format(*link) for link in links)
    body += "".join(JOINT.format(*joint) for joint in joints)
    (tmp_path / "walker.urdf").write_text(f'<robot name="walker">{body}</robot>')
    toml = robot_copy(tmp_path, "compass", 'urdf = "compass.urdf.xacro"', 'urdf = "walker.urdf"')
    toml.write_text(re.sub(r"\[parameters\]\n(.*\n){2}", "", toml.read_text()))
    capfd.readouterr()
    err = refused(toml, "walker.urdf", words)
    printed = capfd.readouterr()
    assert "Error:" not in printed.err + printed.out and "urdfdom" not in printed.err, printed
    assert "Error:" not in err
