<?xml version="1.0"?>
<!--
  7-DoF Franka Emika Panda-class arm with its parallel gripper, for pbd.

  Kinematics: the manufacturer's published modified-DH parameters (Franka Control
  Interface documentation, "Robot and interface specifications"):
    d1 = 0.333, d3 = 0.316, a4 = 0.0825, a5 = -0.0825, d5 = 0.384, a7 = 0.088,
    flange d = 0.107; the hand is rotated -pi/4 about the flange z axis and the
    TCP (point between the fingertips) is 0.1034 m along the hand z axis.
  Limits: published joint position, velocity and acceleration limits. The
  `acceleration` attribute on <limit> is a pbd extension (standard URDF parsers
  ignore unknown attributes); pbd.control.robot reads it.
  Geometry: visuals are simple cylinders and boxes; collision geometry is Franka's
  published collision meshes (franka_description, as packaged by example-robot-data
  6.0.0; Apache-2.0, panda_collision/LICENSE), checked as convex hulls
  (pbd.motion). The fingers carry no collision geometry here: the gripper's
  finger boxes at the current opening stand for them (pbd.motion.scene).
  No inertials: pbd controls kinematically.
-->
<robot name="panda">
  <material name="white"><color rgba="0.92 0.92 0.92 1"/></material>
  <material name="dark"><color rgba="0.25 0.25 0.25 1"/></material>

  <link name="panda_link0">
    <visual><origin xyz="0 0 0.07"/><geometry><cylinder radius="0.08" length="0.14"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="panda_collision/link0.stl"/></geometry></collision>
  </link>
  <link name="panda_link1">
    <visual><origin xyz="0 0 -0.095"/><geometry><cylinder radius="0.065" length="0.19"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="panda_collision/link1.stl"/></geometry></collision>
  </link>
  <link name="panda_link2">
    <visual><origin xyz="0 -0.158 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.06" length="0.25"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="panda_collision/link2.stl"/></geometry></collision>
  </link>
  <link name="panda_link3">
    <visual><origin xyz="0.04 0 -0.06"/><geometry><cylinder radius="0.06" length="0.12"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="panda_collision/link3.stl"/></geometry></collision>
  </link>
  <link name="panda_link4">
    <visual><origin xyz="-0.0825 0.19 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.055" length="0.26"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="panda_collision/link4.stl"/></geometry></collision>
  </link>
  <link name="panda_link5">
    <visual><origin xyz="0 0.04 -0.13"/><geometry><cylinder radius="0.055" length="0.2"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="panda_collision/link5.stl"/></geometry></collision>
  </link>
  <link name="panda_link6">
    <visual><origin xyz="0.044 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.05" length="0.13"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="panda_collision/link6.stl"/></geometry></collision>
  </link>
  <link name="panda_link7">
    <visual><origin xyz="0 0 0.06"/><geometry><cylinder radius="0.045" length="0.1"/></geometry><material name="dark"/></visual>
    <collision><geometry><mesh filename="panda_collision/link7.stl"/></geometry></collision>
  </link>
  <link name="panda_link8"/>
  <link name="panda_hand">
    <visual><origin xyz="0 0 0.03"/><geometry><box size="0.05 0.2 0.06"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="panda_collision/hand.stl"/></geometry></collision>
  </link>
  <link name="panda_leftfinger">
    <visual><origin xyz="0 0.01 0.027"/><geometry><box size="0.02 0.02 0.054"/></geometry><material name="dark"/></visual>
  </link>
  <link name="panda_rightfinger">
    <visual><origin xyz="0 -0.01 0.027"/><geometry><box size="0.02 0.02 0.054"/></geometry><material name="dark"/></visual>
  </link>
  <link name="panda_tcp"/>

  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/><child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.175" acceleration="15.0" effort="87"/>
  </joint>
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/><child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" velocity="2.175" acceleration="7.5" effort="87"/>
  </joint>
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/><child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.175" acceleration="10.0" effort="87"/>
  </joint>
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/><child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" velocity="2.175" acceleration="12.5" effort="87"/>
  </joint>
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/><child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.61" acceleration="15.0" effort="12"/>
  </joint>
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/><child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" velocity="2.61" acceleration="20.0" effort="12"/>
  </joint>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/><child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.61" acceleration="20.0" effort="12"/>
  </joint>
  <joint name="panda_joint8" type="fixed">
    <parent link="panda_link7"/><child link="panda_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <joint name="panda_hand_joint" type="fixed">
    <parent link="panda_link8"/><child link="panda_hand"/>
    <origin xyz="0 0 0" rpy="0 0 -0.7853981633974483"/>
  </joint>
  <joint name="panda_finger_joint1" type="prismatic">
    <parent link="panda_hand"/><child link="panda_leftfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.04" velocity="0.2" effort="20"/>
  </joint>
  <joint name="panda_finger_joint2" type="prismatic">
    <parent link="panda_hand"/><child link="panda_rightfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.04" velocity="0.2" effort="20"/>
    <mimic joint="panda_finger_joint1"/>
  </joint>
  <joint name="panda_tcp_joint" type="fixed">
    <parent link="panda_hand"/><child link="panda_tcp"/>
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
  </joint>
</robot>
