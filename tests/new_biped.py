"""A 3D biped gaitopt has never seen, written as a new user would: a URDF and a robot.toml.

Point feet; per leg a hip roll (x), a hip pitch (y) and a knee (y); a 9 kg pelvis on a free-flyer;
a ROS ``<transmission>`` block per joint, as ROS URDFs have. Each joint kind has its own limits
(effort, velocity, range), so the URDF's limits are per joint. The robot.toml follows the README's
key reference: feet, actuation, the mirror map (swap the legs; negate base_y, the roll and yaw
rates and the roll joints) and bent knees as the nominal pose.
"""

from __future__ import annotations

from pathlib import Path

#: (effort N m, velocity rad/s, lower, upper) of each joint kind.
LIMITS = {"hip_roll": (30.0, 8.0, -0.5, 0.5), "hip_pitch": (40.0, 10.0, -1.5, 1.5)}
LIMITS["knee"] = (60.0, 12.0, 0.0, 2.4)
THIGH, SHANK, HIP_WIDTH = 0.4, 0.4, 0.2


def _box_inertia(mass: float, x: float, y: float, z: float) -> str:
    ixx, iyy, izz = (mass * (b * b + c * c) / 12 for b, c in ((y, z), (x, z), (x, y)))
    return f'<inertia ixx="{ixx:.6g}" iyy="{iyy:.6g}" izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/>'


def _rod(name: str, mass: float, length: float, rgba: str) -> str:
    """A link whose body hangs down from its joint as a thin rod of ``length``."""
    return f"""
  <link name="{name}">
    <inertial><origin xyz="0 0 {-length / 2}"/><mass value="{mass}"/>
      {_box_inertia(mass, 0.05, 0.05, length)}</inertial>
    <visual><origin xyz="0 0 {-length / 2}"/><geometry><cylinder radius="0.025" length="{length}"/></geometry>
      <material name="{name}_colour"><color rgba="{rgba}"/></material></visual>
  </link>"""


def _joint(name: str, kind: str, parent: str, child: str, xyz: str, axis: str) -> str:
    effort, velocity, lower, upper = LIMITS[kind]
    return f"""
  <joint name="{name}" type="revolute">
    <parent link="{parent}"/><child link="{child}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>
    <limit effort="{effort}" velocity="{velocity}" lower="{lower}" upper="{upper}"/>
  </joint>
  <transmission name="{name}_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="{name}"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="{name}_motor"><mechanicalReduction>9</mechanicalReduction></actuator>
  </transmission>"""


def _leg(side: str, y: float, rgba: str) -> str:
    return (
        _joint(f"hip_roll_{side}", "hip_roll", "pelvis", f"hip_{side}", f"0 {y} 0", "1 0 0")
        + f"""
  <link name="hip_{side}">
    <inertial><mass value="0.5"/>{_box_inertia(0.5, 0.06, 0.06, 0.06)}</inertial>
  </link>"""
        + _joint(f"hip_pitch_{side}", "hip_pitch", f"hip_{side}", f"thigh_{side}", "0 0 0", "0 1 0")
        + _rod(f"thigh_{side}", 2.0, THIGH, rgba)
        + _joint(f"knee_{side}", "knee", f"thigh_{side}", f"shank_{side}", f"0 0 {-THIGH}", "0 1 0")
        + _rod(f"shank_{side}", 1.0, SHANK, rgba)
        + f"""
  <joint name="foot_{side}_fixed" type="fixed">
    <parent link="shank_{side}"/><child link="foot_{side}"/><origin xyz="0 0 {-SHANK}"/>
  </joint>
  <link name="foot_{side}"/>"""
    )


URDF = (
    """<?xml version="1.0"?>
<robot name="strider">
  <link name="pelvis">
    <inertial><mass value="9.0"/>"""
    + _box_inertia(9.0, 0.15, 0.3, 0.12)
    + """</inertial>
    <visual><geometry><box size="0.15 0.3 0.12"/></geometry>
      <material name="pelvis_grey"><color rgba="0.35 0.35 0.4 1"/></material></visual>
  </link>"""
    + _leg("l", HIP_WIDTH / 2, "0.85 0.33 0.10 1")
    + _leg("r", -HIP_WIDTH / 2, "0.00 0.45 0.74 1")
    + "\n</robot>\n"
)

ROBOT_TOML = """# A new 3D biped, written from the README's robot.toml reference.
name = "strider"
urdf = "strider.urdf"
summary = "A new user's 3D biped: point feet, hip roll, hip pitch and knee per leg, 9 kg pelvis."
root_joint = "free-flyer"
feet = ["foot_l", "foot_r"]          # stance (left), then the swing foot (right)
hip_frame = "pelvis"
actuated = ["hip_roll_l", "hip_pitch_l", "knee_l", "hip_roll_r", "hip_pitch_r", "knee_r"]
contact = "point"
swing_clearance = true
clearance_height = 0.03

[symmetry]
swap = [["hip_roll_l", "hip_roll_r"], ["hip_pitch_l", "hip_pitch_r"], ["knee_l", "knee_r"]]
negate = ["base_y", "base_wx", "base_wz", "hip_roll_l", "hip_roll_r"]

[nominal]                            # bent knees: thighs forward (-), shanks back (+)
hip_pitch_l = -0.4
knee_l = 0.8
hip_pitch_r = -0.4
knee_r = 0.8
"""


def write_biped(directory: Path, toml_extra: str = "") -> Path:
    """The robot's files in ``directory`` (created); the robot.toml's path. ``toml_extra`` is
    appended to the robot.toml (e.g. a ``[bounds]`` table)."""
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "strider.urdf").write_text(URDF)
    toml = directory / "robot.toml"
    toml.write_text(ROBOT_TOML + toml_extra)
    return toml
