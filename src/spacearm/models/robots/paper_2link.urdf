<?xml version="1.0"?>
<!-- The paper's two-link planar arm (z axes, x-y plane). With base=fixed and gravity=(0, -9.8, 0) it is spacearm's FixedBaseArm; with base=planar it is FreeFloatingArm.
     Written by scripts/make_robots.py; do not edit by hand. -->
<robot name="paper_2link">
  <link name="base">
    <!-- spacecraft base for base=planar|free: spacearm's BaseParams default (m0 = 100 kg, I0 = 20 kg m^2 about z; the same about x and y so that the inertia is physical); the link frame is its centre of mass -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="100"/>
      <inertia ixx="20" ixy="0" ixz="0" iyy="20" iyz="0" izz="20"/>
    </inertial>
  </link>
  <link name="link1">
    <!-- Lewis, Abdallah and Dawson, Control of Robot Manipulators (the two-link arm the paper cites for CTC): point masses m1 = m2 = 1 kg at the link ends, a1 = a2 = 1 m; I = 0 (point mass) -->
    <inertial>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="link2">
    <!-- Lewis, Abdallah and Dawson, Control of Robot Manipulators (the two-link arm the paper cites for CTC): point masses m1 = m2 = 1 kg at the link ends, a1 = a2 = 1 m; I = 0 (point mass) -->
    <inertial>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="end_effector"/>
  <joint name="joint1" type="continuous">
    <!-- mount at (0.5, 0) m from the base centre of mass (BaseParams); continuous: the paper gives no limit -->
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="joint2" type="continuous">
    <!-- a1 = 1 m -->
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="ee" type="fixed">
    <!-- a2 = 1 m -->
    <parent link="link2"/>
    <child link="end_effector"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
