<?xml version="1.0"?>
<!-- A 3-joint arm on a 150 kg satellite (tutorial: your own URDF on a free base). -->
<robot name="my_arm">
  <link name="satellite">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="150.0"/>
      <inertia ixx="25.0" ixy="0" ixz="0" iyy="25.0" iyz="0" izz="25.0"/>
    </inertial>
    <collision><geometry><box size="1.0 1.0 1.0"/></geometry></collision>
  </link>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 0.4"/>
      <mass value="6.0"/>
      <inertia ixx="0.33" ixy="0" ixz="0" iyy="0.33" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="0.35 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.17" iyz="0" izz="0.17"/>
    </inertial>
  </link>
  <link name="wrist">
    <inertial>
      <origin xyz="0.05 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <joint name="shoulder_yaw" type="revolute">
    <parent link="satellite"/><child link="upper_arm"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="80" velocity="2.0"/>
  </joint>
  <joint name="elbow_pitch" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0 0 0.8"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="60" velocity="2.0"/>
  </joint>
  <joint name="wrist_pitch" type="revolute">
    <parent link="forearm"/><child link="wrist"/>
    <origin xyz="0.7 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="20" velocity="3.0"/>
  </joint>
</robot>
