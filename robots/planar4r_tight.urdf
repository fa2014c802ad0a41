<?xml version="1.0"?>
<!-- The planar 4R of planar4r.urdf with tighter joint limits (the example where only the self-motion tracks
     the sweep paths/planar4r_sweep.csv): revolute joints about z, links of
     length 1 along x, every joint limited to [-11pi/18, 11pi/18] (110 degrees); end-effector frame "ee" at the tip. An xy
     task leaves it two degrees of redundancy. -->
<robot name="planar4r_tight">
  <link name="base">
    <visual><origin xyz="0 0 -0.08" rpy="0 0 0"/><geometry><cylinder radius="0.15" length="0.1"/></geometry>
      <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material></visual>
  </link>
  <link name="link1">
    <visual><origin xyz="0.5 0 0" rpy="0 0 0"/><geometry><box size="1 0.08 0.04"/></geometry>
      <material name="link1_colour"><color rgba="0.20 0.45 0.80 1"/></material></visual>
  </link>
  <link name="link2">
    <visual><origin xyz="0.5 0 0" rpy="0 0 0"/><geometry><box size="1 0.08 0.04"/></geometry>
      <material name="link2_colour"><color rgba="0.90 0.55 0.15 1"/></material></visual>
  </link>
  <link name="link3">
    <visual><origin xyz="0.5 0 0" rpy="0 0 0"/><geometry><box size="1 0.08 0.04"/></geometry>
      <material name="link3_colour"><color rgba="0.25 0.65 0.35 1"/></material></visual>
  </link>
  <link name="link4">
    <visual><origin xyz="0.5 0 0" rpy="0 0 0"/><geometry><box size="1 0.08 0.04"/></geometry>
      <material name="link4_colour"><color rgba="0.60 0.30 0.70 1"/></material></visual>
  </link>
  <link name="ee">
    <visual><geometry><sphere radius="0.04"/></geometry>
      <material name="ee_dark"><color rgba="0.15 0.15 0.15 1"/></material></visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.9198621771937625" upper="1.9198621771937625" effort="100" velocity="1"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.9198621771937625" upper="1.9198621771937625" effort="100" velocity="1"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.9198621771937625" upper="1.9198621771937625" effort="100" velocity="1"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.9198621771937625" upper="1.9198621771937625" effort="100" velocity="1"/>
  </joint>
  <joint name="ee_joint" type="fixed">
    <parent link="link4"/>
    <child link="ee"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
