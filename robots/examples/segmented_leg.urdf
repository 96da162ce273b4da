<?xml version="1.0"?>
<!-- A segmented leg: thigh and shank (0.26 m each) with a torsional knee spring instead of the
     telescopic leg. Trunk, hip and hip spring as CHLS (d = 0, linear 10 Nm/rad, J_l = 0.11 on the
     thigh). The shank and foot are massless, so the knee moves no mass: it is held at its spring's
     rest in flight (the knee bent by 2 x 0.3 rad, the foot 0.497 m straight below the hip) and reset
     there at liftoff. Trunk frame turned half a turn about z as in every bundled file: local +x is
     world -x, and the 0 1 0 axes turn counter-clockwise in the x-z view. -->
<robot name="segmented_leg" xmlns:hopper="urn:hopper-pin:1">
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
  <link name="trunk">
    <inertial>
      <mass value="12.0"/>
      <inertia ixx="0.5" ixy="0" ixz="0" iyy="0.5" iyz="0" izz="0.5"/>
    </inertial>
    <visual>
      <geometry><box size="0.16 0.16 0.5"/></geometry>
    </visual>
  </link>
  <joint name="hip" type="revolute">
    <parent link="trunk"/>
    <child link="thigh"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-1e6" upper="1e6" velocity="1e6"/>
  </joint>
  <!-- thigh: forward and down, 0.3 rad from the vertical; massless with the leg's inertia -->
  <link name="thigh">
    <inertial>
      <mass value="0"/>
      <inertia ixx="0.11" ixy="0" ixz="0" iyy="0.11" iyz="0" izz="0.11"/>
    </inertial>
    <visual>
      <origin xyz="-0.038418 0 -0.124200" rpy="0 -0.3 0"/>
      <geometry><cylinder length="0.26" radius="0.03"/></geometry>
    </visual>
  </link>
  <joint name="knee" type="revolute">
    <parent link="thigh"/>
    <child link="shank"/>
    <origin xyz="-0.076836 0 -0.248400"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-1e6" upper="1e6" velocity="1e6"/>
  </joint>
  <!-- shank: back and down to the foot -->
  <link name="shank">
    <visual>
      <origin xyz="0.038418 0 -0.124200" rpy="0 0.3 0"/>
      <geometry><cylinder length="0.26" radius="0.02"/></geometry>
    </visual>
  </link>
  <joint name="ankle_fixed" type="fixed">
    <parent link="shank"/>
    <child link="foot"/>
    <origin xyz="0.076836 0 -0.248400"/>
  </joint>
  <link name="foot">
    <visual>
      <geometry><sphere radius="0.025"/></geometry>
    </visual>
  </link>
  <hopper:spring joint="hip" law="linear" rest="0.0" stiffness="10.0"/>
  <hopper:spring joint="knee" law="linear" rest="0.0" stiffness="18.0"/>
  <hopper:foot link="foot" radius="0.0" axis="0 0 -1"/>
  <hopper:coordinate joint="hip" symbol="phi"/>
</robot>
