<?xml version="1.0"?>
<!--
  6-DoF Universal Robots UR5e-class arm, for pbd.

  Kinematics: the manufacturer's published DH parameters (UR "DH parameters for
  calculations of kinematics and dynamics"): d1 = 0.1625, a2 = -0.425,
  a3 = -0.3922, d4 = 0.1333, d5 = 0.0997, d6 = 0.0996, laid out in the frame
  convention of the ROS-Industrial ur_description (base_link is the DH base
  rotated by pi about z; tool0 is the DH tool frame).
  Limits: published position (+-2 pi, elbow +-pi) and speed (pi rad/s) limits.
  UR publishes no joint acceleration limits; the `acceleration` attribute (a pbd
  extension) carries a conservative 10 rad/s^2 (override it at load time).
  Geometry: simple cylinders (visual = collision). No inertials.
-->
<robot name="ur5e">
  <material name="grey"><color rgba="0.7 0.7 0.72 1"/></material>
  <material name="blue"><color rgba="0.3 0.5 0.75 1"/></material>

  <link name="base_link">
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.075" length="0.08"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.075" length="0.08"/></geometry></collision>
  </link>
  <link name="base_link_inertia"/>
  <link name="shoulder_link">
    <visual><origin xyz="0 0 -0.04"/><geometry><cylinder radius="0.06" length="0.12"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 -0.04"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <link name="upper_arm_link">
    <visual><origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.055" length="0.425"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.055" length="0.425"/></geometry></collision>
  </link>
  <link name="forearm_link">
    <visual><origin xyz="-0.1961 0 0.007" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.045" length="0.3922"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="-0.1961 0 0.007" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.045" length="0.3922"/></geometry></collision>
  </link>
  <link name="wrist_1_link">
    <visual><origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.04" length="0.11"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.04" length="0.11"/></geometry></collision>
  </link>
  <link name="wrist_2_link">
    <visual><origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.04" length="0.1"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.04" length="0.1"/></geometry></collision>
  </link>
  <link name="wrist_3_link">
    <visual><origin xyz="0 0 -0.02"/><geometry><cylinder radius="0.04" length="0.04"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 -0.02"/><geometry><cylinder radius="0.04" length="0.04"/></geometry></collision>
  </link>
  <link name="flange"/>
  <link name="tool0"/>

  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/><child link="base_link_inertia"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/><child link="shoulder_link"/>
    <origin xyz="0 0 0.1625" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" acceleration="10.0" effort="150"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" acceleration="10.0" effort="150"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.141592653589793" acceleration="10.0" effort="150"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0.1333" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" acceleration="10.0" effort="28"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 -0.0997 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" acceleration="10.0" effort="28"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0.0996 0" rpy="1.5707963267948966 3.141592653589793 3.141592653589793"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" acceleration="10.0" effort="28"/>
  </joint>
  <joint name="wrist_3-flange" type="fixed">
    <parent link="wrist_3_link"/><child link="flange"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/><child link="tool0"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
  </joint>
</robot>
