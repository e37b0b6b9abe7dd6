<?xml version="1.0"?>
<!-- fgdyn bundled model: rrr - planar 3-link RRR arm in the vertical x-z plane (fixed base),
     the 3R arm we use as the running example of Xie & Dellaert's factor-graph
     dynamics formulation (inverse / forward / hybrid dynamics).
     Joints j1, j2, j3 about +y (gravity along -z acts in the plane of motion);
     links along +x of their frames; at q = 0 the arm is stretched along +x.
     Parameters (fgdyn specification, uniform rods):
       link1: l = 1.0 m, m = 2.0 kg;  link2: l = 0.8 m, m = 1.5 kg;  link3: l = 0.6 m, m = 1.0 kg.
     CoM at mid-length; inertia about the CoM m*l^2/12 about the transverse axes (y, z):
       2.0*1.0^2/12 = 0.166666666667, 1.5*0.8^2/12 = 0.08, 1.0*0.6^2/12 = 0.03 kg m^2,
     and 1e-4 kg m^2 about the rod axis (x).
     End-effector frame "tool" fixed at the tip of link3. Written by hand for fgdyn. -->
<robot name="rrr">
  <link name="base_link"/>

  <joint name="j1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159265359" upper="3.14159265359" effort="200" velocity="10"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.166666666667" iyz="0" izz="0.166666666667"/>
    </inertial>
  </link>

  <joint name="j2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159265359" upper="3.14159265359" effort="100" velocity="10"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.08"/>
    </inertial>
  </link>

  <joint name="j3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159265359" upper="3.14159265359" effort="50" velocity="10"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.3 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.03"/>
    </inertial>
  </link>

  <!-- end-effector frame at the tip of link3 -->
  <joint name="tool_joint" type="fixed">
    <parent link="link3"/>
    <child link="tool"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
