<?xml version='1.0' encoding='utf-8'?>
<robot xmlns:drake="http://drake.mit.edu" name="mesh_arm">
  <material name="orange">
    <color rgba="0.95 0.45 0.1 1" />
  </material>
  <material name="grey">
    <color rgba="0.35 0.35 0.38 1" />
  </material>
  <link name="base_link">
    <inertial>
      <mass value="5.0" />
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://mesh_arm/meshes/visual/base_link.obj" />
      </geometry>
      <material name="grey" />
    </visual>
    <collision>
      <geometry>
        <mesh filename="package://mesh_arm/meshes/collision/base_link.obj" />
      </geometry>
    </collision>
  </link>
  <link name="link_1">
    <inertial>
      <mass value="5.0" />
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://mesh_arm/meshes/visual/link_1.obj" />
      </geometry>
      <material name="orange" />
    </visual>
    <collision>
      <geometry>
        <mesh filename="package://mesh_arm/meshes/collision/link_1.obj" />
      </geometry>
    </collision>
  </link>
  <link name="link_2">
    <inertial>
      <mass value="5.0" />
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://mesh_arm/meshes/visual/link_2.obj" />
      </geometry>
      <material name="orange" />
    </visual>
    <collision>
      <geometry>
        <mesh filename="package://mesh_arm/meshes/collision/link_2.obj" />
      </geometry>
    </collision>
  </link>
  <link name="link_3">
    <inertial>
      <mass value="5.0" />
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://mesh_arm/meshes/visual/link_3.obj" />
      </geometry>
      <material name="orange" />
    </visual>
    <collision>
      <geometry>
        <mesh filename="package://mesh_arm/meshes/collision/link_3.obj" />
      </geometry>
    </collision>
  </link>
  <link name="link_4">
    <inertial>
      <mass value="5.0" />
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://mesh_arm/meshes/visual/link_4.obj" />
      </geometry>
      <material name="orange" />
    </visual>
    <collision>
      <geometry>
        <mesh filename="package://mesh_arm/meshes/collision/link_4.obj" />
      </geometry>
    </collision>
  </link>
  <link name="tool0" />
  <joint name="joint_1" type="continuous">
    <parent link="base_link" />
    <child link="link_1" />
    <origin xyz="0 0 0.2" />
    <axis xyz="0 0 1" />
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1" />
    <child link="link_2" />
    <origin xyz="0 0 0.25" />
    <axis xyz="0 1 0" />
    <limit lower="-1.6" upper="1.6" effort="100" velocity="2" />
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2" />
    <child link="link_3" />
    <origin xyz="0 0 0.5" />
    <axis xyz="0 1 0" />
    <limit lower="-2.4" upper="2.4" effort="100" velocity="2" />
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3" />
    <child link="link_4" />
    <origin xyz="0 0 0.4" />
    <axis xyz="0 0 1" />
    <limit lower="-3.1" upper="3.1" effort="20" velocity="3" />
  </joint>
  <joint name="joint_tool0" type="fixed">
    <parent link="link_4" />
    <child link="tool0" />
    <origin xyz="0 0 0.08" />
  </joint>
  <drake:collision_filter_group name="drake_occl_filter_base_link__link_2">
    <drake:member link="base_link" />
    <drake:member link="link_2" />
    <drake:ignored_collision_filter_group name="drake_occl_filter_base_link__link_2" />
  </drake:collision_filter_group>
</robot>
