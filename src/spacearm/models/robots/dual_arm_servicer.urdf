<?xml version="1.0"?>
<!-- Two 7-DOF arms on one servicer: a kinematic tree (load with base='free').
     Written by scripts/make_robots.py; do not edit by hand. -->
<robot name="dual_arm_servicer">
  <link name="base">
    <!-- servicer bus: 500 kg, a 1.5 m cube (uniform box); the class of ESA's e.Deorbit and ClearSpace-1 servicers (about 500 kg) -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="500"/>
      <inertia ixx="187.5" ixy="0" ixz="0" iyy="187.5" iyz="0" izz="187.5"/>
    </inertial>
  </link>
  <link name="left_shoulder_yaw_link">
    <!-- link masses of a few kg and 1 m booms: the order of magnitude of lightweight servicing arms (chosen for spacearm); uniform cylinders of radius 0.05 m, centre of mass at mid-length -->
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.00375" ixy="0" ixz="0" iyy="0.011875" iyz="0" izz="0.011875"/>
    </inertial>
  </link>
  <joint name="left_shoulder_yaw" type="revolute">
    <!-- +-270 deg, 100 N m, 0.5 rad/s (orders of magnitude of space-arm joints, chosen for spacearm) -->
    <parent link="base"/>
    <child link="left_shoulder_yaw_link"/>
    <origin xyz="0.75 0.4 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="left_shoulder_pitch_link">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.00375" ixy="0" ixz="0" iyy="0.011875" iyz="0" izz="0.011875"/>
    </inertial>
  </link>
  <joint name="left_shoulder_pitch" type="revolute">
    <parent link="left_shoulder_yaw_link"/>
    <child link="left_shoulder_pitch_link"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="left_shoulder_roll_link">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.00625" ixy="0" ixz="0" iyy="0.419791666667" iyz="0" izz="0.419791666667"/>
    </inertial>
  </link>
  <joint name="left_shoulder_roll" type="revolute">
    <parent link="left_shoulder_pitch_link"/>
    <child link="left_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="left_elbow_link">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.335833333333" iyz="0" izz="0.335833333333"/>
    </inertial>
  </link>
  <joint name="left_elbow" type="revolute">
    <parent link="left_shoulder_roll_link"/>
    <child link="left_elbow_link"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="left_forearm_roll_link">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.00791666666667" iyz="0" izz="0.00791666666667"/>
    </inertial>
  </link>
  <joint name="left_forearm_roll" type="revolute">
    <parent link="left_elbow_link"/>
    <child link="left_forearm_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="left_wrist_pitch_link">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.00791666666667" iyz="0" izz="0.00791666666667"/>
    </inertial>
  </link>
  <joint name="left_wrist_pitch" type="revolute">
    <parent link="left_forearm_roll_link"/>
    <child link="left_wrist_pitch_link"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="left_wrist_roll_link">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00125" ixy="0" ixz="0" iyy="0.00395833333333" iyz="0" izz="0.00395833333333"/>
    </inertial>
  </link>
  <joint name="left_wrist_roll" type="revolute">
    <parent link="left_wrist_pitch_link"/>
    <child link="left_wrist_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="left_end_effector"/>
  <joint name="left_tool" type="fixed">
    <parent link="left_wrist_roll_link"/>
    <child link="left_end_effector"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="right_shoulder_yaw_link">
    <!-- link masses of a few kg and 1 m booms: the order of magnitude of lightweight servicing arms (chosen for spacearm); uniform cylinders of radius 0.05 m, centre of mass at mid-length -->
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.00375" ixy="0" ixz="0" iyy="0.011875" iyz="0" izz="0.011875"/>
    </inertial>
  </link>
  <joint name="right_shoulder_yaw" type="revolute">
    <!-- +-270 deg, 100 N m, 0.5 rad/s (orders of magnitude of space-arm joints, chosen for spacearm) -->
    <parent link="base"/>
    <child link="right_shoulder_yaw_link"/>
    <origin xyz="0.75 -0.4 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="right_shoulder_pitch_link">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.00375" ixy="0" ixz="0" iyy="0.011875" iyz="0" izz="0.011875"/>
    </inertial>
  </link>
  <joint name="right_shoulder_pitch" type="revolute">
    <parent link="right_shoulder_yaw_link"/>
    <child link="right_shoulder_pitch_link"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="right_shoulder_roll_link">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.00625" ixy="0" ixz="0" iyy="0.419791666667" iyz="0" izz="0.419791666667"/>
    </inertial>
  </link>
  <joint name="right_shoulder_roll" type="revolute">
    <parent link="right_shoulder_pitch_link"/>
    <child link="right_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="right_elbow_link">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.335833333333" iyz="0" izz="0.335833333333"/>
    </inertial>
  </link>
  <joint name="right_elbow" type="revolute">
    <parent link="right_shoulder_roll_link"/>
    <child link="right_elbow_link"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="right_forearm_roll_link">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.00791666666667" iyz="0" izz="0.00791666666667"/>
    </inertial>
  </link>
  <joint name="right_forearm_roll" type="revolute">
    <parent link="right_elbow_link"/>
    <child link="right_forearm_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="right_wrist_pitch_link">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.00791666666667" iyz="0" izz="0.00791666666667"/>
    </inertial>
  </link>
  <joint name="right_wrist_pitch" type="revolute">
    <parent link="right_forearm_roll_link"/>
    <child link="right_wrist_pitch_link"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="right_wrist_roll_link">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00125" ixy="0" ixz="0" iyy="0.00395833333333" iyz="0" izz="0.00395833333333"/>
    </inertial>
  </link>
  <joint name="right_wrist_roll" type="revolute">
    <parent link="right_wrist_pitch_link"/>
    <child link="right_wrist_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="100" velocity="0.5"/>
  </joint>
  <link name="right_end_effector"/>
  <joint name="right_tool" type="fixed">
    <parent link="right_wrist_roll_link"/>
    <child link="right_end_effector"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
</robot>
