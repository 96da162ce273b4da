<?xml version="1.0"?>
<!--
  One-legged hopper with a trunk, a leg with rotational inertia, a torsional hip spring and a
  prismatic leg spring (Ossadnik et al., ICRA 2021). Conventions: docs/conventions.md.

  Kinematic chain (q = [x, z, theta, phi, l], nq = nv = 5):
    world -base_x (prismatic x)-> base_x_link -base_z (prismatic z)-> base_z_link
          -pitch (revolute, trunk angle theta)-> trunk -hip (revolute, phi)-> upper_leg
          -leg (prismatic, leg length l)-> foot
  The pitch frame is turned half a turn about z and the leg frame half a turn about x so that
  Pinocchio keeps its fast aligned joint types (PX, PZ, RY, RY, PZ) while positive angles are
  counter-clockwise in the x-z view and positive l points down the leg.

  Springs and the foot radius are not URDF; they live in hopper:* extension elements that
  Pinocchio ignores and hopper_pin parses itself.
-->
<robot name="hopper" xmlns:xacro="http://www.ros.org/wiki/xacro"
       xmlns:hopper="urn:hopper-pin:1">
  <xacro:arg name="mass" default="12.0"/>
  <xacro:arg name="trunk_inertia" default="0.5"/>
  <xacro:arg name="leg_inertia" default="0.11"/>
  <xacro:arg name="l0" default="0.5"/>
  <xacro:arg name="d" default="0.0"/>
  <xacro:arg name="leg_stiffness" default="3000.0"/>
  <xacro:arg name="hip_law" default="linear"/>
  <xacro:arg name="hip_stiffness" default="10.0"/>
  <xacro:arg name="hip_rest" default="0.0"/>
  <xacro:arg name="foot_radius" default="0.0"/>
  <!-- optional stored initial guesses for the gait search: "z,theta,phi,xdot,thetadot,phidot",
       for the point foot and for the paper's 5 cm foot -->
  <xacro:arg name="guess" default=""/>
  <xacro:arg name="guess_round_foot" default=""/>

  <xacro:property name="l0" value="$(arg l0)"/>
  <xacro:property name="d" value="$(arg d)"/>
  <xacro:property name="foot_radius" value="$(arg foot_radius)"/>
  <xacro:property name="guess" value="$(arg guess)"/>
  <xacro:property name="guess_round_foot" value="$(arg guess_round_foot)"/>

  <material name="trunk_blue"><color rgba="0.25 0.45 0.80 1"/></material>
  <material name="leg_grey"><color rgba="0.55 0.55 0.55 1"/></material>
  <material name="foot_red"><color rgba="0.85 0.25 0.20 1"/></material>

  <link name="world"/>
  <link name="base_x_link"/>
  <link name="base_z_link"/>

  <joint name="base_x" type="prismatic">
    <parent link="world"/>
    <child link="base_x_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1e6" upper="1e6" effort="0" velocity="1e6"/>
  </joint>

  <joint name="base_z" type="prismatic">
    <parent link="base_x_link"/>
    <child link="base_z_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1e6" upper="1e6" effort="0" velocity="1e6"/>
  </joint>

  <joint name="pitch" type="revolute">
    <parent link="base_z_link"/>
    <child link="trunk"/>
    <origin xyz="0 0 0" rpy="0 0 ${pi}"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1e6" upper="1e6" effort="0" velocity="1e6"/>
  </joint>

  <!-- trunk: mass M (the leg's mass lumped in), inertia J_b about the CoM at the frame origin -->
  <link name="trunk">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="$(arg mass)"/>
      <inertia ixx="$(arg trunk_inertia)" ixy="0" ixz="0" iyy="$(arg trunk_inertia)" iyz="0"
               izz="$(arg trunk_inertia)"/>
    </inertial>
    <visual>
      <origin xyz="0 0 ${0.25 - d if d > 0 else 0.0}"/>
      <geometry><box size="0.16 0.16 0.5"/></geometry>
      <material name="trunk_blue"/>
    </visual>
  </link>

  <!-- hip: d below the CoM along the trunk axis -->
  <joint name="hip" type="revolute">
    <parent link="trunk"/>
    <child link="upper_leg"/>
    <origin xyz="0 0 ${-d}" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1e6" upper="1e6" effort="0" velocity="1e6"/>
  </joint>

  <!-- leg: no mass, equivalent rotational inertia J_l -->
  <link name="upper_leg">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="$(arg leg_inertia)" ixy="0" ixz="0" iyy="$(arg leg_inertia)" iyz="0"
               izz="$(arg leg_inertia)"/>
    </inertial>
    <visual>
      <origin xyz="0 0 ${-0.25 * l0}"/>
      <geometry><cylinder radius="0.03" length="${0.5 * l0}"/></geometry>
      <material name="leg_grey"/>
    </visual>
  </link>

  <!-- leg length l: hip to foot (to the foot sphere's centre), positive down the leg -->
  <joint name="leg" type="prismatic">
    <parent link="upper_leg"/>
    <child link="foot"/>
    <origin xyz="0 0 0" rpy="${pi} 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="10" effort="0" velocity="1e6"/>
  </joint>

  <!-- foot: massless; lower leg drawn from the foot up, sliding in the upper leg -->
  <link name="foot">
    <visual>
      <origin xyz="0 0 ${-0.25 * l0}"/>
      <geometry><cylinder radius="0.018" length="${0.5 * l0}"/></geometry>
      <material name="leg_grey"/>
    </visual>
    <visual>
      <geometry><sphere radius="${foot_radius if foot_radius > 0 else 0.025}"/></geometry>
      <material name="foot_red"/>
    </visual>
  </link>

  <hopper:spring joint="hip" law="$(arg hip_law)" stiffness="$(arg hip_stiffness)"
                 rest="$(arg hip_rest)"/>
  <hopper:spring joint="leg" law="linear" stiffness="$(arg leg_stiffness)" rest="${l0}"/>
  <hopper:foot link="foot" radius="${foot_radius}"/>
  <hopper:coordinate joint="hip" symbol="phi"/>
  <hopper:coordinate joint="leg" symbol="l"/>
  <xacro:if value="${guess_round_foot != ''}">
    <hopper:guess reduced_state="${guess_round_foot}" foot.radius="0.05"/>
  </xacro:if>
  <xacro:if value="${guess != ''}">
    <hopper:guess reduced_state="${guess}"/>
  </xacro:if>
</robot>
