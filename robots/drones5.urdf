<?xml version="1.0"?>
<!-- Five velocity-controlled drones of the paper's Sec. V-B (n = 15): each drone is a
     chain of three prismatic joints (x, y, z) from the world, ending in a sphere of
     radius 0.25 m. Joint limits keep the sphere inside the 6 m x 6 m x 3 m box
     (x, y in [-3, 3], z in [0, 3]) shrunk by the radius. -->
<robot name="drones5">
  <link name="world"/>
  <link name="drone0_x">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="drone0_x" type="prismatic"><parent link="world"/><child link="drone0_x"/><axis xyz="1 0 0"/><limit lower="-2.75" upper="2.75" velocity="1.0" effort="10"/></joint>
  <link name="drone0_y">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="drone0_y" type="prismatic"><parent link="drone0_x"/><child link="drone0_y"/><axis xyz="0 1 0"/><limit lower="-2.75" upper="2.75" velocity="1.0" effort="10"/></joint>
  <link name="drone0">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><sphere radius="0.25"/></geometry><material name="d0"><color rgba="0.9 0.1 0.1 1"/></material></visual>
    <collision><geometry><sphere radius="0.25"/></geometry></collision>
  </link>
  <joint name="drone0_z" type="prismatic"><parent link="drone0_y"/><child link="drone0"/><axis xyz="0 0 1"/><limit lower="0.25" upper="2.75" velocity="1.0" effort="10"/></joint>
  <link name="drone1_x">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="drone1_x" type="prismatic"><parent link="world"/><child link="drone1_x"/><axis xyz="1 0 0"/><limit lower="-2.75" upper="2.75" velocity="1.0" effort="10"/></joint>
  <link name="drone1_y">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="drone1_y" type="prismatic"><parent link="drone1_x"/><child link="drone1_y"/><axis xyz="0 1 0"/><limit lower="-2.75" upper="2.75" velocity="1.0" effort="10"/></joint>
  <link name="drone1">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><sphere radius="0.25"/></geometry><material name="d1"><color rgba="0.1 0.7 0.1 1"/></material></visual>
    <collision><geometry><sphere radius="0.25"/></geometry></collision>
  </link>
  <joint name="drone1_z" type="prismatic"><parent link="drone1_y"/><child link="drone1"/><axis xyz="0 0 1"/><limit lower="0.25" upper="2.75" velocity="1.0" effort="10"/></joint>
  <link name="drone2_x">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="drone2_x" type="prismatic"><parent link="world"/><child link="drone2_x"/><axis xyz="1 0 0"/><limit lower="-2.75" upper="2.75" velocity="1.0" effort="10"/></joint>
  <link name="drone2_y">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="drone2_y" type="prismatic"><parent link="drone2_x"/><child link="drone2_y"/><axis xyz="0 1 0"/><limit lower="-2.75" upper="2.75" velocity="1.0" effort="10"/></joint>
  <link name="drone2">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><sphere radius="0.25"/></geometry><material name="d2"><color rgba="0.1 0.3 0.9 1"/></material></visual>
    <collision><geometry><sphere radius="0.25"/></geometry></collision>
  </link>
  <joint name="drone2_z" type="prismatic"><parent link="drone2_y"/><child link="drone2"/><axis xyz="0 0 1"/><limit lower="0.25" upper="2.75" velocity="1.0" effort="10"/></joint>
  <link name="drone3_x">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="drone3_x" type="prismatic"><parent link="world"/><child link="drone3_x"/><axis xyz="1 0 0"/><limit lower="-2.75" upper="2.75" velocity="1.0" effort="10"/></joint>
  <link name="drone3_y">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="drone3_y" type="prismatic"><parent link="drone3_x"/><child link="drone3_y"/><axis xyz="0 1 0"/><limit lower="-2.75" upper="2.75" velocity="1.0" effort="10"/></joint>
  <link name="drone3">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><sphere radius="0.25"/></geometry><material name="d3"><color rgba="0.95 0.85 0.1 1"/></material></visual>
    <collision><geometry><sphere radius="0.25"/></geometry></collision>
  </link>
  <joint name="drone3_z" type="prismatic"><parent link="drone3_y"/><child link="drone3"/><axis xyz="0 0 1"/><limit lower="0.25" upper="2.75" velocity="1.0" effort="10"/></joint>
  <link name="drone4_x">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="drone4_x" type="prismatic"><parent link="world"/><child link="drone4_x"/><axis xyz="1 0 0"/><limit lower="-2.75" upper="2.75" velocity="1.0" effort="10"/></joint>
  <link name="drone4_y">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="drone4_y" type="prismatic"><parent link="drone4_x"/><child link="drone4_y"/><axis xyz="0 1 0"/><limit lower="-2.75" upper="2.75" velocity="1.0" effort="10"/></joint>
  <link name="drone4">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><sphere radius="0.25"/></geometry><material name="d4"><color rgba="0.7 0.2 0.8 1"/></material></visual>
    <collision><geometry><sphere radius="0.25"/></geometry></collision>
  </link>
  <joint name="drone4_z" type="prismatic"><parent link="drone4_y"/><child link="drone4"/><axis xyz="0 0 1"/><limit lower="0.25" upper="2.75" velocity="1.0" effort="10"/></joint>
</robot>
