<?xml version="1.0"?>
<!--
  arm3: a 3-DOF flexible-joint industrial arm of the ~10 kg payload class, modelled on the
  paper's test arm (base yaw, shoulder pitch, elbow pitch). Numbers and their sources: README.md.
  Zero pose: upper arm vertical (+z), forearm and tool horizontal (+x).
  Pitch axes are (0,-1,0): a positive pitch angle raises the distal link.
  Mass data of fixed children (tool, tool_tip) is lumped into the forearm by the loader.
  Visuals (for viewers only; the simulator reads no <visual>): cylinders sized from the joint
  origins, one per link body and one per drive (axis along the joint axis), the probe and its ball.
-->
<robot name="arm3">
  <material name="base_grey"><color rgba="0.35 0.36 0.40 1"/></material>
  <material name="arm_orange"><color rgba="0.95 0.55 0.10 1"/></material>
  <material name="drive_dark"><color rgba="0.15 0.15 0.18 1"/></material>
  <material name="tool_steel"><color rgba="0.75 0.77 0.80 1"/></material>
  <material name="tip_red"><color rgba="0.85 0.10 0.10 1"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="25.0"/>
      <inertia ixx="0.35" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0.30"/>
    </inertial>
    <!-- Pedestal up to joint1 (z = 0.35 m) and the base yaw drive on top of it. -->
    <visual name="pedestal">
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.14" length="0.30"/></geometry>
      <material name="base_grey"/>
    </visual>
    <visual name="joint1_drive">
      <origin xyz="0 0 0.325" rpy="0 0 0"/>
      <geometry><cylinder radius="0.11" length="0.05"/></geometry>
      <material name="drive_dark"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="turret"/>
    <origin xyz="0 0 0.35" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" effort="300" velocity="3.14"/>
    <dynamics damping="2.0" friction="4.0"/>
  </joint>

  <link name="turret">
    <inertial>
      <origin xyz="0.03 0 0.07" rpy="0 0 0"/>
      <mass value="9.0"/>
      <inertia ixx="0.070" ixy="0" ixz="0" iyy="0.080" iyz="0" izz="0.060"/>
    </inertial>
    <!-- Turret column from joint1 up to the shoulder (joint2 at x 0.10, z 0.15) and the
         shoulder drive, its axis along y. -->
    <visual name="turret_column">
      <origin xyz="0.03 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.10" length="0.14"/></geometry>
      <material name="arm_orange"/>
    </visual>
    <visual name="joint2_drive">
      <origin xyz="0.10 0 0.15" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.08" length="0.18"/></geometry>
      <material name="drive_dark"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="turret"/>
    <child link="upper_arm"/>
    <origin xyz="0.10 0 0.15" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5708" upper="2.3562" effort="400" velocity="2.62"/>
    <dynamics damping="3.0" friction="6.0"/>
  </joint>

  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 0.20" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="0.230" ixy="0" ixz="0" iyy="0.240" iyz="0" izz="0.030"/>
    </inertial>
    <!-- Upper arm from the shoulder to the elbow (joint3 at z 0.45) and the elbow drive. -->
    <visual name="upper_arm_tube">
      <origin xyz="0 0 0.225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.45"/></geometry>
      <material name="arm_orange"/>
    </visual>
    <visual name="joint3_drive">
      <origin xyz="0 0 0.45" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.15"/></geometry>
      <material name="drive_dark"/>
    </visual>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 0 0.45" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.3562" upper="1.5708" effort="200" velocity="3.14"/>
    <dynamics damping="1.5" friction="3.0"/>
  </joint>

  <!-- Forearm inertia given in its principal frame, a rod along the frame's z axis,
       turned onto the link's x axis by the inertial origin's pitch (exercises I = R I R^T). -->
  <link name="forearm">
    <inertial>
      <origin xyz="0.18 0 0" rpy="0 1.5707963267948966 0"/>
      <mass value="7.0"/>
      <inertia ixx="0.100" ixy="0" ixz="0" iyy="0.100" iyz="0" izz="0.012"/>
    </inertial>
    <!-- Forearm from the elbow to the tool flange (x 0.40), along x. -->
    <visual name="forearm_tube">
      <origin xyz="0.20 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.40"/></geometry>
      <material name="arm_orange"/>
    </visual>
  </link>

  <joint name="tool_mount" type="fixed">
    <parent link="forearm"/>
    <child link="tool"/>
    <origin xyz="0.40 0 0" rpy="0 0 0"/>
  </joint>

  <!-- A rigid probe (flange, adapter, stylus): 0.12 m long. -->
  <link name="tool">
    <inertial>
      <origin xyz="0.04 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.006"/>
    </inertial>
    <!-- Flange (0..0.03 m), adapter (0.03..0.06 m) and stylus up to the ball centre (0.12 m). -->
    <visual name="flange">
      <origin xyz="0.015 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.03"/></geometry>
      <material name="tool_steel"/>
    </visual>
    <visual name="adapter">
      <origin xyz="0.045 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
      <material name="tool_steel"/>
    </visual>
    <visual name="stylus">
      <origin xyz="0.09 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.006" length="0.06"/></geometry>
      <material name="tool_steel"/>
    </visual>
  </link>

  <joint name="tool_tip_joint" type="fixed">
    <parent link="tool"/>
    <child link="tool_tip"/>
    <origin xyz="0.12 0 0" rpy="0 0 0"/>
  </joint>

  <!-- The contact point: a 10 mm radius hardened steel ball at the probe's end. -->
  <link name="tool_tip">
    <visual name="ball">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.01"/></geometry>
      <material name="tip_red"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.01"/>
      </geometry>
    </collision>
  </link>
</robot>
