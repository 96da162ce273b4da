<?xml version="1.0"?>
<!-- The paper's CHLS hopper written differently: negative joint axes with compensating origins,
     extra fixed joints and links, other link and joint names. It must give CHLS's fixed point and
     eigenvalues (tests/test_examples.py). Frames: the forward slide is turned half a turn about z
     (its axis -x is world +x); the lift half a turn about x (its axis -z is world +z); then the
     trunk frame is world turned half a turn about y, so the pitch and hip axes 0 -1 0 are world -y
     (counter-clockwise in the x-z view) and the leg's axis 0 0 -1, turned half a turn about x,
     points down the leg. -->
<robot name="chls_rewritten" xmlns:hopper="urn:hopper-pin:1">
  <link name="ground"/>
  <link name="carriage"/>
  <link name="lift_plate"/>
  <link name="mount"/>
  <joint name="slide_forward" type="prismatic">
    <parent link="ground"/>
    <child link="carriage"/>
    <origin rpy="0 0 3.141592653589793" xyz="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit effort="0" lower="-1e6" upper="1e6" velocity="1e6"/>
  </joint>
  <joint name="lift" type="prismatic">
    <parent link="carriage"/>
    <child link="lift_plate"/>
    <origin rpy="3.141592653589793 0 0" xyz="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit effort="0" lower="-1e6" upper="1e6" velocity="1e6"/>
  </joint>
  <joint name="mount_fixed" type="fixed">
    <parent link="lift_plate"/>
    <child link="mount"/>
  </joint>
  <joint name="body_pitch" type="revolute">
    <parent link="mount"/>
    <child link="body"/>
    <axis xyz="0 -1 0"/>
    <limit effort="0" lower="-1e6" upper="1e6" velocity="1e6"/>
  </joint>
  <link name="body">
    <inertial>
      <mass value="12.0"/>
      <inertia ixx="0.5" ixy="0" ixz="0" iyy="0.5" iyz="0" izz="0.5"/>
    </inertial>
    <visual>
      <geometry><box size="0.16 0.16 0.5"/></geometry>
    </visual>
  </link>
  <link name="hip_bracket"/>
  <joint name="bracket_fixed" type="fixed">
    <parent link="body"/>
    <child link="hip_bracket"/>
  </joint>
  <joint name="hip_pitch" type="revolute">
    <parent link="hip_bracket"/>
    <child link="thigh"/>
    <axis xyz="0 -1 0"/>
    <limit effort="0" lower="-1e6" upper="1e6" velocity="1e6"/>
  </joint>
  <link name="thigh">
    <inertial>
      <mass value="0"/>
      <inertia ixx="0.11" ixy="0" ixz="0" iyy="0.11" iyz="0" izz="0.11"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.125"/>
      <geometry><cylinder length="0.25" radius="0.03"/></geometry>
    </visual>
  </link>
  <joint name="leg_slide" type="prismatic">
    <parent link="thigh"/>
    <child link="toe"/>
    <origin rpy="3.141592653589793 0 0" xyz="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit effort="0" lower="-10" upper="0" velocity="1e6"/>
  </joint>
  <link name="toe">
    <visual>
      <geometry><sphere radius="0.025"/></geometry>
    </visual>
  </link>
  <link name="toe_marker"/>
  <joint name="marker_fixed" type="fixed">
    <parent link="toe"/>
    <child link="toe_marker"/>
    <origin xyz="0 0 0.1"/>
  </joint>
  <hopper:spring joint="hip_pitch" law="linear" rest="0.0" stiffness="10.0"/>
  <hopper:spring joint="leg_slide" law="linear" rest="0.5" stiffness="3000.0"/>
  <hopper:foot link="toe" radius="0.0" axis="0 0 -1"/>
  <hopper:coordinate joint="hip_pitch" symbol="phi"/>
  <hopper:coordinate joint="leg_slide" symbol="l"/>
  <hopper:guess reduced_state="0.5597,0,0,5,-1.842,11.00"/>
</robot>
