<?xml version="1.0"?>
<!--
  lab-mpc: the laboratory cart-pole of LaboratorioControle's
  classic-inverted-pendulum-mpc (its public repository, commit e9b6aa7; the
  facts used are in ../shared/data/lab-mpc/README.md): ESP32, 12 V DC motor,
  belt, 0.60 m guide rail.

  Frames as for every rig of this project: x along the rail from the track
  centre, z up, y out of the motion plane; at pendulum joint angle 0 the
  pendulum points straight up (the logs count 180 degrees there: their
  mappings shift the origin).

  Values: from the builders' params/params_pendulum.m, several of which they
  mark as guesses; their firmware compiles in other ones (m = 0.0205 kg,
  I = 0.000207 kg m^2, M = 0.3088 kg). rig.toml's tolerances span both.
    cart M = 0.3702 kg; viscous c = 8.006 N s/m; Coulomb Fc = 0.035 N;
    pendulum: a rod of m = 0.0764 kg, centre of mass l = 0.18 m from the
    pivot, inertia about its centre I = 0.0012 kg m^2 (so 3.675e-3 about
    the pivot); pivot damping b = 0.
  effort = the force their Volt2Force law gives at 12 V and standstill:
  Kt 12 / (Rm r) = 0.1336 * 12 / (10.6919 * 0.0198) = 7.5730 N.
  Geometry not published is assumed and only drives collisions and drawings.
-->
<robot name="lab_mpc">
  <material name="alu"><color rgba="0.70 0.72 0.75 1"/></material>
  <material name="cart"><color rgba="0.15 0.30 0.55 1"/></material>
  <material name="rod"><color rgba="0.90 0.75 0.20 1"/></material>
  <material name="stop"><color rgba="0.25 0.25 0.25 1"/></material>

  <link name="world"/>

  <!-- 0.60 m guide rail; with an assumed 0.10 m cart the centre travels
       +/-0.25 m. -->
  <link name="rail">
    <visual>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.60 0.04 0.02"/></geometry>
      <material name="alu"/>
    </visual>
    <visual name="stop_low">
      <origin xyz="-0.31 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.02 0.05 0.05"/></geometry>
      <material name="stop"/>
    </visual>
    <visual name="stop_high">
      <origin xyz="0.31 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.02 0.05 0.05"/></geometry>
      <material name="stop"/>
    </visual>
    <collision name="stop_low">
      <origin xyz="-0.31 0 -0.005" rpy="0 0 0"/>
      <geometry><box size="0.02 0.05 0.05"/></geometry>
    </collision>
    <collision name="stop_high">
      <origin xyz="0.31 0 -0.005" rpy="0 0 0"/>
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
      <mass value="0.3702"/>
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
    <limit lower="-0.25" upper="0.25" effort="7.5730" velocity="2.0"/>
    <dynamics damping="8.006" friction="0.035"/>
  </joint>

  <!-- A rod with its own inertia (not a point mass): 0.0764 kg, centre of
       mass 0.18 m from the pivot, 0.0012 kg m^2 about its centre. Drawn as a
       0.36 m rod. -->
  <link name="pendulum">
    <inertial>
      <origin xyz="0 0 0.18" rpy="0 0 0"/>
      <mass value="0.0764"/>
      <inertia ixx="1.2e-3" ixy="0" ixz="0" iyy="1.2e-3" iyz="0" izz="1.0e-6"/>
    </inertial>
    <visual name="rod">
      <origin xyz="0 0 0.18" rpy="0 0 0"/>
      <geometry><cylinder radius="0.005" length="0.36"/></geometry>
      <material name="rod"/>
    </visual>
    <collision name="rod">
      <origin xyz="0 0 0.18" rpy="0 0 0"/>
      <geometry><cylinder radius="0.005" length="0.36"/></geometry>
    </collision>
  </link>

  <joint name="pendulum_hinge" type="continuous">
    <parent link="cart"/>
    <child link="pendulum"/>
    <origin xyz="0 0 0.03" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
</robot>
