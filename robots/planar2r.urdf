<?xml version="1.0"?>
<!-- A planar 2R arm: links of length 1 and 1 along x, revolute joints about z; joint 1 in [-3, 3], joint 2
     in [-pi/2, pi/2]; end-effector frame "ee" at the tip. Full stretch (q2 = 0) is its Jacobian
     singularity, at radius 2. Used by the crossability tests. -->
<robot name="planar2r">
  <link name="base"/>
  <link name="link1"/>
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
