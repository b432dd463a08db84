<?xml version="1.0"?>
<!-- A three-link planar arm on a free-floating base (load with base='planar').
     Written by scripts/make_robots.py; do not edit by hand. -->
<robot name="planar_3link">
  <link name="base">
    <!-- base: 50.0 kg, a 0.5 m cube (uniform box); a representative air-bearing test-bed platform, chosen for spacearm -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="50"/>
      <inertia ixx="2.08333333333" ixy="0" ixz="0" iyy="2.08333333333" iyz="0" izz="2.08333333333"/>
    </inertial>
  </link>
  <link name="link1">
    <!-- uniform tube of 2.0 kg, 1.0 m, radius 0.03 m, centre of mass at mid-length (chosen for spacearm) -->
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0009" ixy="0" ixz="0" iyy="0.167116666667" iyz="0" izz="0.167116666667"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <!-- +-170 deg, 20 N m, 2 rad/s: typical of small planar test-bed actuators (chosen for spacearm) -->
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96705972839" upper="2.96705972839" effort="20" velocity="2"/>
  </joint>
  <link name="link2">
    <!-- uniform tube of 1.5 kg, 0.8 m, radius 0.03 m, centre of mass at mid-length (chosen for spacearm) -->
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.000675" ixy="0" ixz="0" iyy="0.0803375" iyz="0" izz="0.0803375"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <!-- +-170 deg, 20 N m, 2 rad/s: typical of small planar test-bed actuators (chosen for spacearm) -->
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96705972839" upper="2.96705972839" effort="20" velocity="2"/>
  </joint>
  <link name="link3">
    <!-- uniform tube of 1.0 kg, 0.6 m, radius 0.03 m, centre of mass at mid-length (chosen for spacearm) -->
    <inertial>
      <origin xyz="0.3 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00045" ixy="0" ixz="0" iyy="0.030225" iyz="0" izz="0.030225"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <!-- +-170 deg, 20 N m, 2 rad/s: typical of small planar test-bed actuators (chosen for spacearm) -->
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96705972839" upper="2.96705972839" effort="20" velocity="2"/>
  </joint>
  <link name="end_effector"/>
  <joint name="ee" type="fixed">
    <parent link="link3"/>
    <child link="end_effector"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
  </joint>
</robot>
