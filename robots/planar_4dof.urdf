<?xml version="1.0"?>
<!-- 4-DoF planar arm of the paper's Sec. V-A: four revolute joints about z,
     rectangular links 0.70 m x 0.15 m (0.05 m thick), joint limits +-360 deg (joint 1)
     and +-120 deg (joints 2-4), |u_i| <= 1 rad/s. -->
<robot name="planar_4dof">
  <link name="base"/>
  <link name="link1">
    <inertial><origin xyz="0.35 0 0"/><mass value="1.0"/><inertia ixx="0.002" iyy="0.041" izz="0.043" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.35 0 0"/><geometry><box size="0.70 0.15 0.05"/></geometry><material name="c1"><color rgba="0.85 0.2 0.2 1"/></material></visual>
    <collision><origin xyz="0.35 0 0"/><geometry><box size="0.70 0.15 0.05"/></geometry></collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/><origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-6.2831853072" upper="6.2831853072" velocity="1.0" effort="10"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0.35 0 0"/><mass value="1.0"/><inertia ixx="0.002" iyy="0.041" izz="0.043" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.35 0 0"/><geometry><box size="0.70 0.15 0.05"/></geometry><material name="c2"><color rgba="0.2 0.7 0.2 1"/></material></visual>
    <collision><origin xyz="0.35 0 0"/><geometry><box size="0.70 0.15 0.05"/></geometry></collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/><origin xyz="0.70 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.0943951024" upper="2.0943951024" velocity="1.0" effort="10"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0.35 0 0"/><mass value="1.0"/><inertia ixx="0.002" iyy="0.041" izz="0.043" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.35 0 0"/><geometry><box size="0.70 0.15 0.05"/></geometry><material name="c3"><color rgba="0.2 0.3 0.85 1"/></material></visual>
    <collision><origin xyz="0.35 0 0"/><geometry><box size="0.70 0.15 0.05"/></geometry></collision>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/><origin xyz="0.70 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.0943951024" upper="2.0943951024" velocity="1.0" effort="10"/>
  </joint>
  <link name="link4">
    <inertial><origin xyz="0.35 0 0"/><mass value="1.0"/><inertia ixx="0.002" iyy="0.041" izz="0.043" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.35 0 0"/><geometry><box size="0.70 0.15 0.05"/></geometry><material name="c4"><color rgba="0.9 0.6 0.1 1"/></material></visual>
    <collision><origin xyz="0.35 0 0"/><geometry><box size="0.70 0.15 0.05"/></geometry></collision>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/><origin xyz="0.70 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.0943951024" upper="2.0943951024" velocity="1.0" effort="10"/>
  </joint>
  <link name="tip"/>
  <joint name="tip_joint" type="fixed"><parent link="link4"/><child link="tip"/><origin xyz="0.70 0 0"/></joint>
</robot>
