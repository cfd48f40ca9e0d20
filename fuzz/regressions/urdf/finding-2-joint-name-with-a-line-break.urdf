<?xml version="1.0"?>
<!--
  The seed rig: a hobby-built cart-pole (chrisdoble/self-balancing-inverted-pendulum).

  Frames: URDF x along the rail, z up, y out of the motion plane. The world
  origin is the track centre at rod height, so the cart joint coordinate is x
  measured from the track centre (the firmware's origin, the far end of the
  track, is 0.4625 m toward -x). +x points toward the motor end, where the
  limit switch sits.

  Values: masses and the pendulum length are published; the pendulum is a
  point mass (inertia about its COM 1e-9 kg m^2, small enough not to move the
  published LQR gains at their sixth digit). Geometry sizes not published are
  assumed and only drive collisions and drawings. Tolerances and sources of every
  value are in rig.toml.
-->
<robot name="seed_cartpole">
  <material name="steel"><color rgba="0.62 0.64 0.68 1"/></material>
  <material name="pla"><color rgba="0.93 0.45 0.12 1"/></material>
  <material name="bob"><color rgba="0.18 0.35 0.75 1"/></material>
  <material name="stop"><color rgba="0.25 0.25 0.25 1"/></material>

  <link name="world"/>

  <!-- Two steel rods (drawn as one bar, 0.96 m long) and the end stops that
       bound the usable travel: cart centre within +/-0.4625 m. -->
  <link name="rail">
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.96 0.04 0.008"/></geometry>
      <material name="steel"/>
    </visual>
    <visual name="stop_low">
      <origin xyz="-0.49 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.02 0.05 0.05"/></geometry>
      <material name="stop"/>
    </visual>
    <visual name="stop_high">
      <origin xyz="0.49 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.02 0.05 0.05"/></geometry>
      <material name="stop"/>
    </visual>
    <collision name="stop_low">
      <origin xyz="-0.49 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.02 0.05 0.05"/></geometry>
    </collision>
    <collision name="stop_high">
      <origin xyz="0.49 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.02 0.05 0.05"/></geometry>
    </collision>
  </link>

  <joint name="world_to_rail" type="fixed">
    <parent link="world"/>
    <child link="rail"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <!-- The 3D-printed cart, 0.035 m wide along the rail. -->
  <link name="cart">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.103"/>
      <inertia ixx="2.0e-5" ixy="0" ixz="0" iyy="2.0e-5" iyz="0" izz="2.0e-5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.035 0.06 0.03"/></geometry>
      <material name="pla"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.035 0.06 0.03"/></geometry>
    </collision>
  </link>

  <!-- Belt drive: x from the track centre. Coulomb friction 0.06 N is the
       offset seen in the steady speeds of the shared step tests (docs/motor-model.md);
       viscous loss is already inside the identified motor model, so damping is 0.
       effort = the force the identified motor model gives at stall on 24 V:
       m1 * c * 24 V = 0.103 * 6.50454 * 24 = 16.079 N. -->
  <joint name="cart_slider" type="prismatic">
    <parent link="rail"/>
    <child link="cart"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4625" upper="0.4625" effort="16.079" velocity="3.0"/>
    <dynamics damping="0.0" friction="0.06"/>
  </joint>

  <!-- Point-mass pendulum: 0.066 kg at 0.43 m from the pivot, drawn as a rod
       and a bob. At joint angle 0 it points straight up. -->
  <link name="pendulum">
    <inertial>
      <origin xyz="0 0 0.43" rpy="0 0 0"/>
      <mass value="0.066"/>
      <inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/>
    </inertial>
    <visual name="rod">
      <origin xyz="0 0 0.215" rpy="0 0 0"/>
      <geometry><cylinder radius="0.003" length="0.43"/></geometry>
      <material name="steel"/>
    </visual>
    <visual name="bob">
      <origin xyz="0 0 0.43" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="bob"/>
    </visual>
    <collision name="rod">
      <origin xyz="0 0 0.215" rpy="0 0 0"/>
      <geometry><cylinder radius="0.003" length="0.43"/></geometry>
    </collision>
    <collision name="bob">
      <origin xyz="0 0 0.43" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
    </collision>
  </link>

  <!-- Hinge normal to the motion plane. Axis -y makes a positive joint angle
       tip the bob toward -x, the project's theta convention. -->
  <joint name="pendulum
hinge" type="continuous">
    <parent link="cart"/>
    <child link="pendulum"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
</robot>
