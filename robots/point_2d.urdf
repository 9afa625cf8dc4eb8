<?xml version="1.0"?>
<!-- Planar point robot of the paper's Fig. 1: two prismatic joints (x, y) and a
     tiny collision sphere, so that the 2-D case runs through the same
     Pinocchio/Coal path as an arm. Units: metres. -->
<robot name="point_2d">
  <material name="blue"><color rgba="0.1 0.3 0.9 1"/></material>
  <link name="world"/>
  <link name="slider_x">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="point">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><sphere radius="0.05"/></geometry><material name="blue"/></visual>
    <collision><geometry><sphere radius="0.01"/></geometry></collision>
  </link>
  <joint name="x" type="prismatic">
    <parent link="world"/><child link="slider_x"/>
    <axis xyz="1 0 0"/>
    <limit lower="-10" upper="10" velocity="1.0" effort="10"/>
  </joint>
  <joint name="y" type="prismatic">
    <parent link="slider_x"/><child link="point"/>
    <axis xyz="0 1 0"/>
    <limit lower="-10" upper="10" velocity="1.0" effort="10"/>
  </joint>
</robot>
