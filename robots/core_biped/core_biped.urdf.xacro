<?xml version="1.0"?>
<!--
  The study's planned core-actuated 3D prototype: two knee-less legs like the compass's (point feet,
  mass at mid-leg), each on a 2-DOF hip (pitch, then roll) at a pelvis, and a torso on the pelvis
  through a 2-DOF core joint (pitch, then roll). The core can tilt the pelvis against the torso to
  lift the swing hip (and foot) clear of the ground. Which joints are actuated is not the URDF's
  business: robots/core_biped/robot.toml drives the core, robots/core_biped_passive/ leaves it free.
  Vary it with xacro arguments, e.g. gaitopt.load_robot("core_biped", torso_mass=8).
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="core_biped">
  <xacro:arg name="leg_length" default="0.8"/>
  <xacro:arg name="leg_mass" default="3.0"/>
  <xacro:arg name="hip_width" default="0.2"/>
  <xacro:arg name="pelvis_mass" default="2.0"/>
  <xacro:arg name="torso_mass" default="6.0"/>
  <xacro:arg name="torso_length" default="0.5"/>
  <xacro:property name="r" value="$(arg leg_length)"/>
  <xacro:property name="m" value="$(arg leg_mass)"/>
  <xacro:property name="w" value="$(arg hip_width)"/>
  <xacro:property name="mp" value="$(arg pelvis_mass)"/>
  <xacro:property name="mt" value="$(arg torso_mass)"/>
  <xacro:property name="lt" value="$(arg torso_length)"/>
  <xacro:property name="radius" value="0.025"/>

  <!-- Slender-body inertias: a point mass would leave the free-flyer's mass matrix singular. -->
  <xacro:macro name="rod" params="mass length">
    <inertia ixx="${mass * length * length / 12}" ixy="0" ixz="0"
             iyy="${mass * length * length / 12}" iyz="0" izz="${mass * radius * radius / 2}"/>
  </xacro:macro>

  <link name="pelvis">
    <inertial>
      <mass value="${mp}"/>
      <inertia ixx="${mp * w * w / 12}" ixy="0" ixz="0" iyy="${mp * radius * radius / 2}" iyz="0"
               izz="${mp * w * w / 12}"/>
    </inertial>
    <visual>
      <origin rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="${radius}" length="${w}"/></geometry>
      <material name="pelvis_grey"><color rgba="0.35 0.35 0.4 1"/></material>
    </visual>
  </link>

  <joint name="core_pitch" type="revolute">
    <parent link="pelvis"/>
    <child link="core"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="100" velocity="10"/>
  </joint>
  <link name="core">
    <inertial>
      <mass value="0.1"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial>
  </link>
  <joint name="core_roll" type="revolute">
    <parent link="core"/>
    <child link="torso"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="100" velocity="10"/>
  </joint>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 ${lt / 2}"/>
      <mass value="${mt}"/>
      <xacro:rod mass="${mt}" length="${lt}"/>
    </inertial>
    <visual>
      <origin xyz="0 0 ${lt / 2}"/>
      <geometry><box size="0.12 0.18 ${lt}"/></geometry>
      <material name="torso_green"><color rgba="0.47 0.67 0.19 1"/></material>
    </visual>
  </link>

  <xacro:macro name="leg" params="side y rgba">
    <joint name="hip_pitch_${side}" type="revolute">
      <parent link="pelvis"/>
      <child link="thigh_${side}"/>
      <origin xyz="0 ${y} 0"/>
      <axis xyz="0 1 0"/>
      <limit lower="-1.2" upper="1.2" effort="100" velocity="10"/>
    </joint>
    <link name="thigh_${side}">
      <inertial>
        <mass value="0.1"/>
        <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
      </inertial>
    </link>
    <joint name="hip_roll_${side}" type="revolute">
      <parent link="thigh_${side}"/>
      <child link="leg_${side}"/>
      <axis xyz="1 0 0"/>
      <limit lower="-0.6" upper="0.6" effort="100" velocity="10"/>
    </joint>
    <link name="leg_${side}">
      <inertial>
        <origin xyz="0 0 ${-r / 2}"/>
        <mass value="${m}"/>
        <xacro:rod mass="${m}" length="${r}"/>
      </inertial>
      <visual>
        <origin xyz="0 0 ${-r / 2}"/>
        <geometry><cylinder radius="${radius}" length="${r}"/></geometry>
        <material name="leg_${side}_colour"><color rgba="${rgba}"/></material>
      </visual>
    </link>
    <joint name="foot_${side}_joint" type="fixed">
      <parent link="leg_${side}"/>
      <child link="foot_${side}"/>
      <origin xyz="0 0 ${-r}"/>
    </joint>
    <link name="foot_${side}"/>
  </xacro:macro>

  <xacro:leg side="l" y="${w / 2}" rgba="0.85 0.33 0.10 1"/>
  <xacro:leg side="r" y="${-w / 2}" rgba="0.00 0.45 0.74 1"/>
</robot>
