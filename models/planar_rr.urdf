<?xml version="1.0"?>
<!-- fgdyn bundled model: planar_rr - planar 2R arm in the x-z plane (fixed base).
     Two uniform rods, length 1 m, mass 1 kg each, links along +x of their frames,
     joints about +y so gravity (-z) acts in the plane of motion.
     Parameters: textbook uniform rod, CoM at mid-length, inertia about the CoM
     m*l^2/12 = 1/12 kg m^2 about the two transverse axes (y, z) and a small
     1e-4 kg m^2 about the rod axis (x) so the tensor is positive definite.
     Written by hand for fgdyn. -->
<robot name="planar_rr">
  <link name="base_link"/>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159265359" upper="3.14159265359" effort="100" velocity="10"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.0833333333333" iyz="0" izz="0.0833333333333"/>
    </inertial>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159265359" upper="3.14159265359" effort="100" velocity="10"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.0833333333333" iyz="0" izz="0.0833333333333"/>
    </inertial>
  </link>

  <!-- end-effector frame at the tip of link2 -->
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool0"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool0"/>
</robot>
