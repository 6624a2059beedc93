<?xml version="1.0"?>
<!-- The Feedback 33-220 TRMS for Foxglove's 3D panel: a tower, a beam on a yaw joint (z) and a pitch joint (y),
     the main rotor at the beam's front (+x), the tail rotor at its back, the counterweight below.
     The live view publishes the joints as /tf (world -> yaw_link -> beam). Sizes approximate the rig's (m). -->
<robot name="trms">
  <link name="world"/>
  <link name="tower">
    <visual><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.015" length="0.5"/></geometry>
      <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material></visual>
  </link>
  <link name="yaw_link"/>
  <link name="beam">
    <visual><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.008" length="0.5"/></geometry>
      <material name="steel"><color rgba="0.7 0.7 0.75 1"/></material></visual>
    <visual><origin xyz="0 0 -0.12"/><geometry><cylinder radius="0.005" length="0.24"/></geometry>
      <material name="steel"/></visual>
    <visual><origin xyz="0 0 -0.24"/><geometry><sphere radius="0.03"/></geometry>
      <material name="black"><color rgba="0.1 0.1 0.1 1"/></material></visual>
  </link>
  <link name="main_rotor">
    <visual><geometry><cylinder radius="0.12" length="0.01"/></geometry>
      <material name="red"><color rgba="0.8 0.2 0.2 0.7"/></material></visual>
  </link>
  <link name="tail_rotor">
    <visual><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.08" length="0.01"/></geometry>
      <material name="blue"><color rgba="0.2 0.3 0.8 0.7"/></material></visual>
  </link>
  <joint name="tower_fixed" type="fixed"><parent link="world"/><child link="tower"/></joint>
  <joint name="yaw" type="continuous"><parent link="world"/><child link="yaw_link"/><origin xyz="0 0 0.5"/><axis xyz="0 0 1"/></joint>
  <joint name="pitch" type="continuous"><parent link="yaw_link"/><child link="beam"/><axis xyz="0 -1 0"/></joint>
  <joint name="main_rotor_fixed" type="fixed"><parent link="beam"/><child link="main_rotor"/><origin xyz="0.25 0 0.03"/></joint>
  <joint name="tail_rotor_fixed" type="fixed"><parent link="beam"/><child link="tail_rotor"/><origin xyz="-0.25 0 0"/></joint>
</robot>
