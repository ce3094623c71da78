<?xml version="1.0"?>
<!--
  arm3: a 3-DOF flexible-joint industrial arm of the ~10 kg payload class, modelled on the
  paper's test arm (base yaw, shoulder pitch, elbow pitch). Numbers and their sources: README.md.
  Zero pose: upper arm vertical (+z), forearm and tool horizontal (+x).
  Pitch axes are (0,-1,0): a positive pitch angle raises the distal link.
  Mass data of fixed children (tool, tool_tip) is lumped into the forearm by the loader.
-->
<robot name="arm3">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="25.0"/>
      <inertia ixx="0.35" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0.30"/>
    </inertial>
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
  </link>

  <joint name="joint3" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 0 0.45" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.3562" upper="1.5708" effort="200" velocity="3.14"/>
    <dynamics damping="1.5" friction="3.0"/>
  </joint>
