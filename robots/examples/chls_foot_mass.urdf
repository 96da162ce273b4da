<?xml version="1.0"?>
<!-- The paper's CHLS hopper with a 1 kg point mass on the foot (the foot link's origin, the sphere's
     centre). The leg joint now moves mass, so it is no longer held in flight: the foot flies on its
     spring, the apex section gains l and ldot, and the touchdown impact takes the foot's momentum.
     Generated from robots/chls.urdf by scripts/build_robots.py. -->
<robot name="chls_foot_mass" xmlns:hopper="urn:hopper-pin:1">
  <material name="trunk_blue">
    <color rgba="0.25 0.45 0.80 1"/>
  </material>
  <material name="leg_grey">
    <color rgba="0.55 0.55 0.55 1"/>
  </material>
  <material name="foot_red">
    <color rgba="0.85 0.25 0.20 1"/>
  </material>
  <link name="world"/>
  <link name="base_x_link"/>
  <link name="base_z_link"/>
  <joint name="base_x" type="prismatic">
    <parent link="world"/>
    <child link="base_x_link"/>
    <axis xyz="1 0 0"/>
    <limit effort="0" lower="-1e6" upper="1e6" velocity="1e6"/>
  </joint>
  <joint name="base_z" type="prismatic">
    <parent link="base_x_link"/>
    <child link="base_z_link"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" lower="-1e6" upper="1e6" velocity="1e6"/>
  </joint>
  <joint name="pitch" type="revolute">
    <parent link="base_z_link"/>
    <child link="trunk"/>
    <origin rpy="0 0 3.141592653589793" xyz="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-1e6" upper="1e6" velocity="1e6"/>
  </joint>
  <!-- trunk: mass M (the leg's mass lumped in), inertia J_b about the CoM at the frame origin -->
  <link name="trunk">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="0.5" ixy="0" ixz="0" iyy="0.5" iyz="0" izz="0.5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0"/>
      <geometry>
        <box size="0.16 0.16 0.5"/>
      </geometry>
      <material name="trunk_blue"/>
    </visual>
  </link>
  <!-- hip: d below the CoM along the trunk axis -->
  <joint name="hip" type="revolute">
    <parent link="trunk"/>
    <child link="upper_leg"/>
    <origin rpy="0 0 0" xyz="0 0 -0.0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-1e6" upper="1e6" velocity="1e6"/>
  </joint>
  <!-- leg: no mass, equivalent rotational inertia J_l -->
  <link name="upper_leg">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0.11" ixy="0" ixz="0" iyy="0.11" iyz="0" izz="0.11"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125"/>
      <geometry>
        <cylinder length="0.25" radius="0.03"/>
      </geometry>
      <material name="leg_grey"/>
    </visual>
  </link>
  <!-- leg length l: hip to foot (to the foot sphere's centre), positive down the leg -->
  <joint name="leg" type="prismatic">
    <parent link="upper_leg"/>
    <child link="foot"/>
    <origin rpy="3.141592653589793 0 0" xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" lower="0" upper="10" velocity="1e6"/>
  </joint>
  <!-- foot: a 1 kg point mass at the sphere's centre -->
  <link name="foot">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125"/>
      <geometry>
        <cylinder length="0.25" radius="0.018"/>
      </geometry>
      <material name="leg_grey"/>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.025"/>
      </geometry>
      <material name="foot_red"/>
    </visual>
  </link>
  <hopper:spring joint="hip" law="linear" rest="0.0" stiffness="10.0"/>
  <hopper:spring joint="leg" law="linear" rest="0.5" stiffness="3000.0"/>
  <hopper:foot link="foot" radius="0.0"/>
  <hopper:coordinate joint="hip" symbol="phi"/>
  <hopper:coordinate joint="leg" symbol="l"/>
</robot>
