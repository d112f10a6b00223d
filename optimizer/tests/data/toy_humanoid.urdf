<?xml version="1.0"?>
<!--
  Hand-written fixture for the Pinocchio golden test (optimizer/tests/golden.rs); its golden values are in
  toy_humanoid_golden.json, made by tools/pinocchio_golden.py (see tools/README.md).

  What it exercises:
  - a massive root link (pelvis) with an offset, rotated inertial frame and a full inertia tensor;
  - a fixed child link carrying mass (torso on the pelvis, toes_r / toes_l on the feet), merged into its parent body;
  - a massless intermediate link (hip_mid_r) between two revolute joints;
  - x, y, z and oblique unit axes, non-zero rpy joint origins;
  - child joints listed out of name order (the parser must sort them by name: hip_l_flex before hip_z_r);
  - contact frames both as massless links (right foot: links heel_r, toe_r, sole_r) and as fixed-joint frames (left
    foot: joints heel_l, toe_l, sole_l).
-->
<robot name="toy_humanoid">
  <link name="pelvis">
    <inertial>
      <origin xyz="0.01 0.0 0.05" rpy="0.1 -0.05 0.2"/>
      <mass value="8.0"/>
      <inertia ixx="0.09" ixy="0.002" ixz="-0.003" iyy="0.07" iyz="0.001" izz="0.08"/>
    </inertial>
  </link>

  <!-- Right leg: hip z, massless link, hip x, knee (oblique), ankle (y). -->
  <joint name="hip_z_r" type="revolute">
    <parent link="pelvis"/>
    <child link="hip_mid_r"/>
    <origin xyz="0.0 -0.09 -0.06" rpy="0.05 0.0 -0.1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.8" effort="200" velocity="10"/>
  </joint>
  <link name="hip_mid_r"/>
  <joint name="hip_x_r" type="revolute">
    <parent link="hip_mid_r"/>
    <child link="thigh_r"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.05 0.0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.9" effort="200" velocity="10"/>
  </joint>
  <link name="thigh_r">
    <inertial>
      <origin xyz="0.0 0.01 -0.18" rpy="0.0 0.0 0.0"/>
      <mass value="7.0"/>
      <inertia ixx="0.11" ixy="0.001" ixz="0.004" iyy="0.12" iyz="-0.002" izz="0.02"/>
    </inertial>
  </link>
  <joint name="knee_r" type="revolute">
    <parent link="thigh_r"/>
    <child link="shank_r"/>
    <origin xyz="0.01 0.0 -0.4" rpy="0.02 -0.1 0.03"/>
    <axis xyz="0 0.96 0.28"/>
    <limit lower="-2.0" upper="0.1" effort="200" velocity="10"/>
  </joint>
  <link name="shank_r">
    <inertial>
      <origin xyz="0.0 0.0 -0.19" rpy="0.05 0.0 0.0"/>
      <mass value="3.5"/>
      <inertia ixx="0.05" ixy="-0.0005" ixz="0.001" iyy="0.048" iyz="0.0008" izz="0.006"/>
    </inertial>
  </link>
  <joint name="ankle_r" type="revolute">
    <parent link="shank_r"/>
    <child link="foot_r"/>
    <origin xyz="0.0 0.0 -0.42" rpy="0.0 0.05 0.0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.9" upper="0.6" effort="150" velocity="10"/>
  </joint>
  <link name="foot_r">
    <inertial>
      <origin xyz="0.05 0.0 -0.03" rpy="0.0 0.1 0.0"/>
      <mass value="1.2"/>
      <inertia ixx="0.002" ixy="0.0001" ixz="-0.0003" iyy="0.006" iyz="0.00005" izz="0.0065"/>
    </inertial>
  </link>
  <!-- Foot children out of name order on purpose. -->
  <joint name="toes_r_weld" type="fixed">
    <parent link="foot_r"/>
    <child link="toes_r"/>
    <origin xyz="0.17 0.0 -0.04" rpy="0.1 0.0 0.2"/>
  </joint>
  <link name="toes_r">
    <inertial>
      <origin xyz="0.02 0.0 -0.005" rpy="0.0 0.0 0.3"/>
      <mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0.00001" ixz="0.00002" iyy="0.0003" iyz="-0.00001" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="toe_r_joint" type="fixed">
    <parent link="foot_r"/>
    <child link="toe_r"/>
    <origin xyz="0.15 0.0 -0.06" rpy="0.0 0.1 0.0"/>
  </joint>
  <link name="toe_r"/>
  <joint name="heel_r_joint" type="fixed">
    <parent link="foot_r"/>
    <child link="heel_r"/>
    <origin xyz="-0.05 0.0 -0.06" rpy="0.0 0.1 0.0"/>
  </joint>
  <link name="heel_r"/>
  <joint name="sole_r_joint" type="fixed">
    <parent link="foot_r"/>
    <child link="sole_r"/>
    <origin xyz="0.05 0.0 -0.07" rpy="0.0 0.1 0.05"/>
  </joint>
  <link name="sole_r"/>

  <!-- Torso welded to the pelvis: a fixed child link carrying mass. -->
  <joint name="torso_weld" type="fixed">
    <parent link="pelvis"/>
    <child link="torso"/>
    <origin xyz="0.0 0.0 0.2" rpy="0.0 0.1 0.0"/>
  </joint>
  <link name="torso">
    <inertial>
      <origin xyz="0.0 0.0 0.25" rpy="0.0 0.0 0.0"/>
      <mass value="20.0"/>
      <inertia ixx="1.2" ixy="0.01" ixz="-0.02" iyy="1.0" iyz="0.015" izz="0.4"/>
    </inertial>
  </link>

  <!-- Left leg: hip (oblique), knee (y), ankle (oblique); contact frames are fixed joints here. -->
  <joint name="hip_l_flex" type="revolute">
    <parent link="pelvis"/>
    <child link="thigh_l"/>
    <origin xyz="0.0 0.09 -0.06" rpy="-0.05 0.02 0.1"/>
    <axis xyz="0 0.8 -0.6"/>
    <limit lower="-1.2" upper="1.0" effort="200" velocity="10"/>
  </joint>
  <link name="thigh_l">
    <inertial>
      <origin xyz="0.0 -0.01 -0.18" rpy="0.0 0.0 0.05"/>
      <mass value="7.0"/>
      <inertia ixx="0.11" ixy="-0.001" ixz="0.004" iyy="0.12" iyz="0.002" izz="0.02"/>
    </inertial>
  </link>
  <joint name="knee_l" type="revolute">
    <parent link="thigh_l"/>
    <child link="shank_l"/>
    <origin xyz="0.01 0.0 -0.4" rpy="-0.02 -0.1 -0.03"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="0.1" effort="200" velocity="10"/>
  </joint>
  <link name="shank_l">
    <inertial>
      <origin xyz="0.0 0.0 -0.19" rpy="-0.05 0.0 0.0"/>
      <mass value="3.5"/>
      <inertia ixx="0.05" ixy="0.0005" ixz="0.001" iyy="0.048" iyz="-0.0008" izz="0.006"/>
    </inertial>
  </link>
  <joint name="ankle_l" type="revolute">
    <parent link="shank_l"/>
    <child link="foot_l"/>
    <origin xyz="0.0 0.0 -0.42" rpy="0.03 0.05 0.0"/>
    <axis xyz="0.28 0.96 0"/>
    <limit lower="-0.9" upper="0.6" effort="150" velocity="10"/>
  </joint>
  <link name="foot_l">
    <inertial>
      <origin xyz="0.05 0.0 -0.03" rpy="0.0 0.1 0.0"/>
      <mass value="1.2"/>
      <inertia ixx="0.002" ixy="-0.0001" ixz="-0.0003" iyy="0.006" iyz="-0.00005" izz="0.0065"/>
    </inertial>
  </link>
  <joint name="toe_l" type="fixed">
    <parent link="foot_l"/>
    <child link="toe_l_point"/>
    <origin xyz="0.15 0.0 -0.06" rpy="0.0 0.1 0.0"/>
  </joint>
  <link name="toe_l_point"/>
  <joint name="sole_l" type="fixed">
    <parent link="foot_l"/>
    <child link="sole_l_point"/>
    <origin xyz="0.05 0.0 -0.07" rpy="0.0 0.1 -0.05"/>
  </joint>
  <link name="sole_l_point"/>
  <joint name="heel_l" type="fixed">
    <parent link="foot_l"/>
    <child link="heel_l_point"/>
    <origin xyz="-0.05 0.0 -0.06" rpy="0.0 0.1 0.0"/>
  </joint>
  <link name="heel_l_point"/>
  <joint name="toes_l_weld" type="fixed">
    <parent link="foot_l"/>
    <child link="toes_l"/>
    <origin xyz="0.17 0.0 -0.04" rpy="-0.1 0.0 -0.2"/>
  </joint>
  <link name="toes_l">
    <inertial>
      <origin xyz="0.02 0.0 -0.005" rpy="0.0 0.0 -0.3"/>
      <mass value="0.3"/>
      <inertia ixx="0.0002" ixy="-0.00001" ixz="0.00002" iyy="0.0003" iyz="0.00001" izz="0.0004"/>
    </inertial>
  </link>
</robot>
