<?xml version="1.0"?>
<!--
  The compass-like planar biped of the expressive-gait study: two rigid knee-less legs of length r with
  a point mass m at each leg's midpoint, no hip mass. Both hip joints measure the leg's absolute angle
  from the vertical (the base only translates), which are exactly the study's coordinates
  q = [q_st, q_sw]: a positive angle puts the hip ahead of that leg's foot.
  Vary it with xacro arguments, e.g. gaitopt.load_robot("compass", leg_length=1.2).
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="compass">
  <xacro:arg name="leg_length" default="1.0"/>
  <xacro:arg name="leg_mass" default="5.0"/>
  <xacro:arg name="leg_radius" default="0.03"/>
  <xacro:property name="r" value="$(arg leg_length)"/>
  <xacro:property name="m" value="$(arg leg_mass)"/>
  <xacro:property name="w" value="$(arg leg_radius)"/>

  <link name="hip">
    <visual>
      <geometry><sphere radius="${2.0 * w}"/></geometry>
      <material name="hip_grey"><color rgba="0.35 0.35 0.4 1"/></material>
    </visual>
  </link>

  <xacro:macro name="leg" params="side rgba">
    <joint name="hip_${side}" type="revolute">
      <parent link="hip"/>
      <child link="leg_${side}"/>
      <axis xyz="0 1 0"/>
      <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="50" velocity="10"/>
    </joint>
    <link name="leg_${side}">
      <!-- A point mass: all inertia comes from the offset, none from the leg's own rotation. -->
      <inertial>
        <origin xyz="0 0 ${-r / 2}"/>
        <mass value="${m}"/>
        <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
      </inertial>
      <visual>
        <origin xyz="0 0 ${-r / 2}"/>
        <geometry><cylinder radius="${w}" length="${r}"/></geometry>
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

  <xacro:leg side="a" rgba="0.85 0.33 0.10 1"/>
  <xacro:leg side="b" rgba="0.00 0.45 0.74 1"/>
</robot>
