<?xml version='1.0' encoding='utf-8'?>
<robot xmlns:xacro="http://ros.org/wiki/xacro" name="motoman_mh5">
  <link name="base_link">
    <collision>
      <origin rpy="0 0 3.14159"/>
      <geometry>
        <mesh filename="package://motoman_mh5/meshes/MH5_BASE_AXIS.stl"/>
      </geometry>
      <material name="yellow">
        <color rgba="0 1 1 1"/>
      </material>
    </collision>
  </link>
  <link name="link_s">
    <collision>
      <geometry>
        <mesh filename="package://motoman_mh5/meshes/MH5_S_AXIS.stl"/>
      </geometry>
      <material name="yellow"/>
    </collision>
  </link>
  <link name="link_l">
    <collision>
      <geometry>
        <mesh filename="package://motoman_mh5/meshes/MH5_L_AXIS.stl"/>
      </geometry>
      <material name="yellow"/>
    </collision>
  </link>
  <link name="link_u">
    <collision>
      <geometry>
        <mesh filename="package://motoman_mh5/meshes/MH5_U_AXIS.stl"/>
      </geometry>
      <material name="yellow"/>
    </collision>
  </link>
  <link name="link_r">
    <collision>
      <geometry>
        <mesh filename="package://motoman_mh5/meshes/MH5_R_AXIS.stl"/>
      </geometry>
      <material name="yellow"/>
    </collision>
  </link>
  <link name="link_b">
    <collision>
      <geometry>
        <mesh filename="package://motoman_mh5/meshes/MH5_B_AXIS.stl"/>
      </geometry>
      <material name="yellow"/>
    </collision>
  </link>
  <link name="link_t">
    <collision>
      <geometry>
        <mesh filename="package://motoman_mh5/meshes/MH5_T_AXIS.stl"/>
      </geometry>
      <material name="yellow"/>
    </collision>
  </link>
  <joint name="joint_s" type="revolute">
    <parent link="base_link"/>
    <child link="link_s"/>
    <origin rpy="0 0 0" xyz="0 0 0.1990"/>
    <axis xyz="0 0 1"/>
    <limit effort="100" lower="-2.9671" upper="2.9671" velocity="2.96"/>
  </joint>
  <joint name="joint_l" type="revolute">
    <parent link="link_s"/>
    <child link="link_l"/>
    <origin rpy="0 0 0" xyz="0.0880 0 0.1310"/>
    <axis xyz="0 1 0"/>
    <limit effort="100" lower="-1.1345" upper="2.6180" velocity="2.96"/>
  </joint>
  <joint name="joint_u" type="revolute">
    <parent link="link_l"/>
    <child link="link_u"/>
    <origin rpy="0 0 0" xyz="0 0 0.3100"/>
    <axis xyz="0 -1 0"/>
    <limit effort="100" lower="-1.0122" upper="3.2218" velocity="2.96"/>
  </joint>
  <joint name="joint_r" type="revolute">
    <parent link="link_u"/>
    <child link="link_r"/>
    <origin rpy="0 0 0" xyz="0.0715 0 0.0399"/>
    <axis xyz="-1 0 0"/>
    <limit effort="100" lower="-3.3161" upper="3.3161" velocity="3.48"/>
  </joint>
  <joint name="joint_b" type="revolute">
    <parent link="link_r"/>
    <child link="link_b"/>
    <origin rpy="0 0 0" xyz="0.2335 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="100" lower="-2.1817" upper="2.1817" velocity="3.48"/>
  </joint>
  <joint name="joint_t" type="revolute">
    <parent link="link_b"/>
    <child link="link_t"/>
    <origin rpy="0 0 0" xyz="0.0865 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit effort="100" lower="-6.2831" upper="6.2831" velocity="6.97"/>
  </joint>
</robot>
