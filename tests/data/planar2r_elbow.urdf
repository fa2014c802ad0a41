<?xml version="1.0"?>
<!-- The planar 2R arm of robots/planar2r.urdf (links of length 1 along x, joints about z) with one
     collision body: a sphere of radius 0.1 m at the elbow (joint2's origin). Used by the collision tests. -->
<robot name="planar2r_elbow">
  <link name="base"/>
  <link name="link1">
    <collision>
      <origin xyz="1 0 0"/>
      <geometry><sphere radius="0.1"/></geometry>
    </collision>
  </link>
  <link name="link2"/>
  <link name="ee"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="1" velocity="1"/>
  </joint>
  <joint name="ee_joint" type="fixed">
    <parent link="link2"/>
    <child link="ee"/>
    <origin xyz="1 0 0"/>
  </joint>
</robot>
