<?xml version="1.0"?>
<!--
  A five-link planar biped in the style of RABBIT (Chevallereau et al. 2003) and Kelly's 2017
  collocation tutorial: torso, two thighs, two shanks, point feet; hips and knees actuated.
  Joint angles: hips relative to the torso, knees relative to the thigh (positive flexes the knee, the
  foot goes behind it). The base (torso) moves in the sagittal x-z plane and pitches about y.
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="five_link">
  <xacro:arg name="thigh_length" default="0.4"/>
  <xacro:arg name="shank_length" default="0.4"/>
  <xacro:arg name="torso_length" default="0.625"/>
  <xacro:property name="lf" value="$(arg thigh_length)"/>
  <xacro:property name="lt" value="$(arg shank_length)"/>
  <xacro:property name="lT" value="$(arg torso_length)"/>

  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.24"/>
      <mass value="12.0"/>
      <inertia ixx="1.33" ixy="0" ixz="0" iyy="1.33" iyz="0" izz="0.1"/>
    </inertial>
    <visual>
      <origin xyz="0 0 ${lT / 2}"/>
      <geometry><box size="0.08 0.12 ${lT}"/></geometry>
      <material name="torso_grey"><color rgba="0.4 0.4 0.45 1"/></material>
    </visual>
  </link>
  <joint name="hip_frame_joint" type="fixed">
    <parent link="torso"/>
    <child link="hip"/>
  </joint>
  <link name="hip"/>

  <xacro:macro name="leg" params="side rgba">
    <joint name="hip_${side}" type="revolute">
      <parent link="torso"/>
      <child link="thigh_${side}"/>
      <axis xyz="0 1 0"/>
      <limit lower="-1.5" upper="1.5" effort="150" velocity="15"/>
    </joint>
    <link name="thigh_${side}">
      <inertial>
        <origin xyz="0 0 -0.11"/>
        <mass value="6.8"/>
        <inertia ixx="0.47" ixy="0" ixz="0" iyy="0.47" iyz="0" izz="0.02"/>
      </inertial>
      <visual>
        <origin xyz="0 0 ${-lf / 2}"/>
        <geometry><cylinder radius="0.035" length="${lf}"/></geometry>
        <material name="thigh_${side}_colour"><color rgba="${rgba}"/></material>
      </visual>
    </link>
    <joint name="knee_${side}" type="revolute">
      <parent link="thigh_${side}"/>
      <child link="shank_${side}"/>
      <origin xyz="0 0 ${-lf}"/>
      <axis xyz="0 1 0"/>
      <limit lower="0.0" upper="2.0" effort="150" velocity="15"/>
    </joint>
    <link name="shank_${side}">
      <inertial>
        <origin xyz="0 0 -0.24"/>
        <mass value="3.2"/>
        <inertia ixx="0.20" ixy="0" ixz="0" iyy="0.20" iyz="0" izz="0.01"/>
      </inertial>
      <visual>
        <origin xyz="0 0 ${-lt / 2}"/>
        <geometry><cylinder radius="0.03" length="${lt}"/></geometry>
        <material name="shank_${side}_colour"><color rgba="${rgba}"/></material>
      </visual>
    </link>
    <joint name="foot_${side}_joint" type="fixed">
      <parent link="shank_${side}"/>
      <child link="foot_${side}"/>
      <origin xyz="0 0 ${-lt}"/>
    </joint>
    <link name="foot_${side}"/>
  </xacro:macro>

  <xacro:leg side="a" rgba="0.85 0.33 0.10 1"/>
  <xacro:leg side="b" rgba="0.00 0.45 0.74 1"/>
</robot>
