<?xml version="1.0"?>
<!--
  pendule_pi: Franco Fusco's Raspberry Pi cart-pole (its public repository,
  commit cd8f613; the facts used are in ../shared/data/pendule-pi/README.md).

  Frames as for every rig of this project: x along the rail from the track
  centre, z up, y out of the motion plane; at pendulum joint angle 0 the
  pendulum points straight up (its logs count 0 at hanging: their mappings
  shift the origin).

  The pendulum is composite, and the URDF carries its real inertia:
    connector m1 = 0.012 kg at the pivot,
    rod       m2 = 0.019 kg, length l = 0.495 m,
    end weight m3 = 0.031 kg at l.
  Total 0.062 kg; first moment (m2/2 + m3) l = 0.0200475 kg m, so the centre
  of mass is 0.0200475 / 0.062 = 0.323347 m from the pivot. Inertia about
  the pivot from the builder's free-swing fit, I0 = I + (m2/4 + m3) l^2 with
  I = 2.749e-4 kg m^2: I0 = 9.03454e-3 kg m^2 (the thin-rod-plus-point
  geometry gives 9.1476e-3, 1.2 % more). About the centre of mass:
  I0 - (m l)^2 / m = 9.03454e-3 - 6.48221e-3 = 2.55233e-3 kg m^2.

  Cart: the base alone, 0.439 kg (the builder's M). The builder's cart law
  M xdd = alpha (u - u0 - fsa sign xd) - beta xd has a Coulomb part
  alpha fsa = 0.030621 * 16.149 = 0.49450 N (here as the slider's friction);
  beta is the motor's back-EMF damping (rig.toml [motor]), so the slider's own
  viscous damping is 0. effort = alpha * 255 = 7.8084 N, the force at full
  PWM and standstill.

  Track: the logs reach +/-0.297 m, the soft limits; usable travel assumed
  +/-0.30 m. Geometry not published is assumed and only drives collisions and
  drawings.
-->
<robot name="pendule_pi">
  <material name="alu"><color rgba="0.70 0.72 0.75 1"/></material>
  <material name="cart"><color rgba="0.20 0.22 0.25 1"/></material>
  <material name="rod"><color rgba="0.85 0.85 0.80 1"/></material>
  <material name="weight"><color rgba="0.80 0.15 0.15 1"/></material>
  <material name="stop"><color rgba="0.25 0.25 0.25 1"/></material>

  <link name="world"/>

  <link name="rail">
    <visual>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.70 0.04 0.02"/></geometry>
      <material name="alu"/>
    </visual>
    <visual name="stop_low">
      <origin xyz="-0.36 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.02 0.05 0.05"/></geometry>
      <material name="stop"/>
    </visual>
    <visual name="stop_high">
      <origin xyz="0.36 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.02 0.05 0.05"/></geometry>
      <material name="stop"/>
    </visual>
    <collision name="stop_low">
      <origin xyz="-0.36 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.02 0.05 0.05"/></geometry>
    </collision>
    <collision name="stop_high">
      <origin xyz="0.36 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.02 0.05 0.05"/></geometry>
    </collision>
  </link>

  <joint name="world_to_rail" type="fixed">
    <parent link="world"/>
    <child link="rail"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="cart">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.439"/>
      <inertia ixx="2.0e-4" ixy="0" ixz="0" iyy="2.0e-4" iyz="0" izz="2.0e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.10 0.08 0.04"/></geometry>
      <material name="cart"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.10 0.08 0.04"/></geometry>
    </collision>
  </link>

  <joint name="cart_slider" type="prismatic">
    <parent link="rail"/>
    <child link="cart"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.30" upper="0.30" effort="7.8084" velocity="2.0"/>
    <dynamics damping="0.0" friction="0.4945"/>
  </joint>

  <!-- One rigid body for connector, rod and end weight: the composite mass,
       centre of mass and inertia worked out in the header. -->
  <link name="pendulum">
    <inertial>
      <origin xyz="0 0 0.323347" rpy="0 0 0"/>
      <mass value="0.062"/>
      <inertia ixx="2.55233e-3" ixy="0" ixz="0" iyy="2.55233e-3" iyz="0" izz="1.0e-6"/>
    </inertial>
    <visual name="connector">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.02 0.02"/></geometry>
      <material name="cart"/>
    </visual>
    <visual name="rod">
      <origin xyz="0 0 0.2475" rpy="0 0 0"/>
      <geometry><cylinder radius="0.004" length="0.495"/></geometry>
      <material name="rod"/>
    </visual>
    <visual name="weight">
      <origin xyz="0 0 0.495" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.02"/></geometry>
      <material name="weight"/>
    </visual>
    <collision name="rod">
      <origin xyz="0 0 0.2475" rpy="0 0 0"/>
      <geometry><cylinder radius="0.004" length="0.495"/></geometry>
    </collision>
    <collision name="weight">
      <origin xyz="0 0 0.495" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.02"/></geometry>
    </collision>
  </link>

  <!-- The builder's free-swing fit: viscous pivot damping 7.771e-4 N m s. -->
  <joint name="pendulum_hinge" type="continuous">
    <parent link="cart"/>
    <child link="pendulum"/>
    <origin xyz="0 0 0.03" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <dynamics damping="7.771e-4" friction="0.0"/>
  </joint>
</robot>
