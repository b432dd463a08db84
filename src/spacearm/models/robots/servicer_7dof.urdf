<?xml version="1.0"?>
<!-- A 7-DOF spatial arm on a free-flying servicer (load with base='free').
     Written by scripts/make_robots.py; do not edit by hand. -->
<robot name="servicer_7dof">
  <link name="base">
    <!-- servicer bus: 500 kg, a 1.5 m cube (uniform box); the class of ESA's e.Deorbit and ClearSpace-1 servicers (about 500 kg) -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="500"/>
      <inertia ixx="187.5" ixy="0" ixz="0" iyy="187.5" iyz="0" izz="187.5"/>
    </inertial>
  </link>
  <link name="shoulder_yaw_link">
    <!-- link masses of a few kg and 1 m booms: the order of magnitude of lightweight servicing arms (chosen for spacearm); uniform cylinders of radius 0.05 m, centre of mass at mid-length -->
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.00375" ixy="0" ixz="0" iyy="0.011875" iyz="0" izz="0.011875"/>
    </inertial>
  </link>
  <joint name="shoulder_yaw" type="revolute">
    <!-- +-270 deg, 100 N m, 0.5 rad/s (orders of magnitude of space-arm joints, chosen for spacearm) -->
    <parent link="base"/>
    <child link="shoulder_yaw_link"/>
    <origin xyz="0.75 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="shoulder_pitch_link">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.00375" ixy="0" ixz="0" iyy="0.011875" iyz="0" izz="0.011875"/>
    </inertial>
  </link>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="shoulder_yaw_link"/>
    <child link="shoulder_pitch_link"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="shoulder_roll_link">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.00625" ixy="0" ixz="0" iyy="0.419791666667" iyz="0" izz="0.419791666667"/>
    </inertial>
  </link>
  <joint name="shoulder_roll" type="revolute">
    <parent link="shoulder_pitch_link"/>
    <child link="shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="elbow_link">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.335833333333" iyz="0" izz="0.335833333333"/>
    </inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="shoulder_roll_link"/>
    <child link="elbow_link"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="forearm_roll_link">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.00791666666667" iyz="0" izz="0.00791666666667"/>
    </inertial>
  </link>
  <joint name="forearm_roll" type="revolute">
    <parent link="elbow_link"/>
    <child link="forearm_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="wrist_pitch_link">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.00791666666667" iyz="0" izz="0.00791666666667"/>
    </inertial>
  </link>
  <joint name="wrist_pitch" type="revolute">
    <parent link="forearm_roll_link"/>
    <child link="wrist_pitch_link"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="wrist_roll_link">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00125" ixy="0" ixz="0" iyy="0.00395833333333" iyz="0" izz="0.00395833333333"/>
    </inertial>
  </link>
  <joint name="wrist_roll" type="revolute">
    <parent link="wrist_pitch_link"/>
    <child link="wrist_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="end_effector"/>
  <joint name="tool" type="fixed">
    <parent link="wrist_roll_link"/>
    <child link="end_effector"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
</robot>
