"""ROS URDFs from example-robot-data load: the validator checks the model's own joints only, not the
``<joint>`` references inside ``<transmission>`` blocks. The independent fact is Pinocchio's own
parser on the same file."""

from pathlib import Path

import pinocchio as pin
import pytest
from example_robot_data import robots_loader

import gaitopt
from gaitopt.model.robot import RobotError, validate_urdf

BIPEDS = ["talos", "talos_full", "bolt", "icub", "icub_reduced", "romeo", "simple_humanoid", "g1"]
BIPEDS += ["alexander"]
QUADRUPEDS = ["anymal", "anymal_c", "hyq", "solo8", "solo12", "go1", "go2", "a1", "b1", "laikago"]
QUADRUPEDS += ["quadruped"]


def _urdf(name: str) -> Path:
    loader = robots_loader.ROBOTS[name]
    root = Path(robots_loader.getModelPath(f"{loader.path}/{loader.urdf_subpath}"))
    return root / loader.path / loader.urdf_subpath / loader.urdf_filename


@pytest.mark.parametrize("name", BIPEDS + QUADRUPEDS)
def test_example_robot_data_legged_urdfs_load(name):
    path = _urdf(name)
    expected = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    model = gaitopt.load_model(path, "free-flyer")
    assert (model.nq, model.nv, model.njoints) == (expected.nq, expected.nv, expected.njoints)
    assert list(model.names) == list(expected.names)[:1] + ["root"] + list(expected.names)[2:]


def test_talos_has_transmissions_and_loads():
    text = _urdf("talos").read_text()
    assert "<transmission" in text  # the case the validator used to refuse
    gaitopt.load_model(_urdf("talos"), "free-flyer")


def test_a_real_joint_with_a_missing_link_is_still_refused():
    xml = """<robot name="r"><link name="a"/>
      <joint name="j" type="revolute"><parent link="a"/><child link="nowhere"/></joint>
      <transmission name="t"><joint name="j"/><actuator name="m"/></transmission></robot>"""
    with pytest.raises(RobotError, match="joint 'j' has child link 'nowhere'"):
        validate_urdf(xml)
