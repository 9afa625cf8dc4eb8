<?xml version='1.0' encoding='utf-8'?>
<robot xmlns:xacro="http://ros.org/wiki/xacro" name="motoman_sia10d">
  <link name="world">
    <origin rpy="0 0 0" xyz="0 0 0"/>
  </link>
  <link name="base_link">
    <collision>
      <geometry>
        <mesh filename="package://motoman_sia10d/meshes/MOTOMAN_BASE.stl"/>
      </geometry>
      <material name="yellow">
        <color rgba="0 1 1 1"/>
      </material>
    </collision>
    <inertial>
      <mass value="400"/>
      <inertia ixx="1.0" ixy="0.0" ixz="0.0" iyy="1.0" iyz="0.0" izz="1.0"/>
    </inertial>
  </link>
  <link name="link_s">
    <collision>
      <geometry>
        <mesh filename="package://motoman_sia10d/meshes/MOTOMAN_AXIS_S.stl"/>
      </geometry>
      <material name="yellow"/>
    </collision>
    <inertial>
      <mass value="13.746057"/>
      <inertia ixx="0.070027808" ixy="0.0" ixz="0.0" iyy="0.077808312" iyz="0.0" izz="0.043654657"/>
      <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0046451930 -0.018976267"/>
    </inertial>
  </link>
  <link name="link_l">
    <collision>
      <origin rpy="1.57 3.1416 0" xyz="0 0 0"/>
      <geometry>
        <mesh filename="package://motoman_sia10d/meshes/MOTOMAN_AXIS_L.stl"/>
      </geometry>
      <material name="yellow"/>
    </collision>
    <inertial>
      <mass value="5.227999"/>
      <inertia ixx="0.016063413" ixy="0.0" ixz="0.0" iyy="0.10522920" iyz="0.0" izz="0.10250891"/>
      <origin rpy="0.0 0.0 0.0" xyz="0.11422130 0.0 0.018935113"/>
    </inertial>
  </link>
  <link name="link_e">
    <collision>
      <origin rpy="0 0 3.1415" xyz="0 0 0"/>
      <geometry>
        <mesh filename="package://motoman_sia10d/meshes/MOTOMAN_AXIS_E.stl"/>
      </geometry>
      <material name="yellow"/>
    </collision>
    <inertial>
      <mass value="4.7092004"/>
      <inertia ixx="0.030190273" ixy="0.0" ixz="0.0" iyy="0.030943336" iyz="0.0" izz="0.0096760191"/>
      <origin rpy="0.0 0.0 0.0" xyz="0.0 -0.011901001 -0.036023969"/>
    </inertial>
  </link>
  <link name="link_u">
    <collision>
      <origin rpy="1.57 -3.1415 0" xyz="0 0 0"/>
      <geometry>
        <mesh filename="package://motoman_sia10d/meshes/MOTOMAN_AXIS_U.stl"/>
      </geometry>
      <material name="yellow"/>
    </collision>
    <inertial>
      <mass value="3.1488649"/>
      <inertia ixx="0.083840132" ixy="0.0" ixz="0.0" iyy="0.0061641860" iyz="0.0" izz="0.083291837"/>
      <origin rpy="0.0 0.0 0.0" xyz="0.0 -0.015659426 0.13525753"/>
    </inertial>
  </link>
  <link name="link_r">
    <collision>
      <origin rpy="0 0 3.1416" xyz="0 0 0"/>
      <geometry>
        <mesh filename="package://motoman_sia10d/meshes/MOTOMAN_AXIS_R.stl"/>
      </geometry>
      <material name="yellow"/>
    </collision>
    <inertial>
      <mass value="3.0270943"/>
      <inertia ixx="0.017471059" ixy="0.0" ixz="0.0" iyy="0.017175292" iyz="0.0" izz="0.0049008824"/>
      <origin rpy="0.0 0.0 0.0" xyz="0.0 -0.011271807 -0.0416"/>
    </inertial>
  </link>
  <link name="link_b">
    <collision>
      <origin rpy="-1.57 0 3.1416" xyz="0 0 0"/>
      <geometry>
        <mesh filename="package://motoman_sia10d/meshes/MOTOMAN_AXIS_B.stl"/>
      </geometry>
      <material name="yellow"/>
    </collision>
    <inertial>
      <mass value="2.3902999"/>
      <inertia ixx="0.080" ixy="0.0" ixz="0.0" iyy="0.0038377449" iyz="0.0" izz="0.080"/>
      <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0074364051 0.078721289"/>
    </inertial>
  </link>
  <link name="link_t">
    <collision>
      <geometry>
        <mesh filename="package://motoman_sia10d/meshes/MOTOMAN_AXIS_T.stl"/>
      </geometry>
      <material name="yellow"/>
    </collision>
    <inertial>
      <mass value="0.63670412"/>
      <inertia ixx="0.00058471221" ixy="0.0" ixz="0.0" iyy="0.0005929671" iyz="0.0" izz="0.001081389"/>
      <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.0"/>
    </inertial>
  </link>
  <joint name="world-base" type="fixed">
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <parent link="world"/>
    <child link="base_link"/>
  </joint>
  <joint name="joint_s" type="revolute">
    <parent link="base_link"/>
    <child link="link_s"/>
    <origin rpy="0 0 0" xyz="0 0 0.36"/>
    <axis xyz="0 0 1"/>
    <limit effort="100" lower="-3.1415" upper="3.1415" velocity="2.9670"/>
  </joint>
  <joint name="joint_l" type="revolute">
    <parent link="link_s"/>
    <child link="link_l"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="100" lower="-1.9198" upper="1.9198" velocity="2.9670"/>
  </joint>
  <joint name="joint_e" type="revolute">
    <parent link="link_l"/>
    <child link="link_e"/>
    <origin rpy="0 0 0" xyz="0 0 0.36"/>
    <axis xyz="0 0 1"/>
    <limit effort="100" lower="-2.9670" upper="2.9670" velocity="2.9670"/>
  </joint>
  <joint name="joint_u" type="revolute">
    <parent link="link_e"/>
    <child link="link_u"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="100" lower="-2.3561" upper="2.3561" velocity="2.9670"/>
  </joint>
  <joint name="joint_r" type="revolute">
    <parent link="link_u"/>
    <child link="link_r"/>
    <origin rpy="0 0 0" xyz="0 0 0.360"/>
    <axis xyz="0 0 -1"/>
    <limit effort="100" lower="-3.1415" upper="3.1415" velocity="3.4906"/>
  </joint>
  <joint name="joint_b" type="revolute">
    <parent link="link_r"/>
    <child link="link_b"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="100" lower="-1.9198" upper="1.9198" velocity="3.4906"/>
  </joint>
  <joint name="joint_t" type="revolute">
    <parent link="link_b"/>
    <child link="link_t"/>
    <origin rpy="0 0 0" xyz="0 0 0.155"/>
    <axis xyz="0 0 -1"/>
    <limit effort="100" lower="-3.1415" upper="3.1415" velocity="6.9813"/>
  </joint>
  <link name="base"/>
  <joint name="base_link-base" type="fixed">
    <origin rpy="0 0 0" xyz="0 0 0.360"/>
    <parent link="base_link"/>
    <child link="base"/>
  </joint>
</robot>
