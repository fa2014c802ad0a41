<?xml version="1.0"?>
<!-- The planar 3-DOF arm of the paper (Fig. 1, Eq. 12): revolute joints about z, links of length 4, 2
     and 1 along x, every joint limited to [-pi/3, pi/3]; end-effector frame "ee" at the tip. -->
<robot name="planar3r">
  <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="link_blue"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="link_orange"><color rgba="0.90 0.55 0.15 1"/></material>
  <material name="link_green"><color rgba="0.25 0.65 0.35 1"/></material>
  <material name="joint_dark"><color rgba="0.15 0.15 0.15 1"/></material>

  <link name="base">
    <visual>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.45" length="0.3"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <link name="link1">
    <visual>
      <origin xyz="2 0 0" rpy="0 0 0"/>
      <geometry><box size="4 0.24 0.12"/></geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <geometry><cylinder radius="0.2" length="0.2"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>

  <link name="link2">
    <visual>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <geometry><box size="2 0.2 0.12"/></geometry>
      <material name="link_orange"/>
    </visual>
    <visual>
      <geometry><cylinder radius="0.17" length="0.2"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>

  <link name="link3">
    <visual>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <geometry><box size="1 0.16 0.12"/></geometry>
      <material name="link_green"/>
    </visual>
    <visual>
      <geometry><cylinder radius="0.14" length="0.2"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>

  <link name="ee">
    <visual>
      <geometry><sphere radius="0.1"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0471975511965976" upper="1.0471975511965976" effort="100" velocity="1"/>
  </joint>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="4 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0471975511965976" upper="1.0471975511965976" effort="100" velocity="1"/>
  </joint>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0471975511965976" upper="1.0471975511965976" effort="100" velocity="1"/>
  </joint>

  <joint name="ee_joint" type="fixed">
    <parent link="link3"/>
    <child link="ee"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
