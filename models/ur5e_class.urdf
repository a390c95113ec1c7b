<?xml version="1.0"?>
<!-- GENERATED: see models/README.md. UR5e-class 6-DoF arm (our own model, not
     Universal Robots' files): kinematics from the published UR5e DH table,
     primitive geometry, inertias of uniform-density primitives scaled to the
     published link masses.  Units: m, kg, kg m^2, rad, rad/s, N m. -->
<robot name="ur5e_class" xmlns:drake="http://drake.mit.edu">
  <material name="grey"><color rgba="0.75 0.76 0.78 1"/></material>
  <material name="blue"><color rgba="0.25 0.45 0.70 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.17 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.008325" ixy="0" ixz="0" iyy="0.008325" iyz="0" izz="0.01125"/>
    </inertial>
    <visual name="base_link_visual_0">
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.09"/></geometry>
      <material name="dark"/>
    </visual>
    <collision name="base_link_collision_0">
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.09"/></geometry>
    </collision>
  </link>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 -0.0075" rpy="0 0 0"/>
      <mass value="3.761"/>
      <inertia ixx="0.00909691875" ixy="0" ixz="0" iyy="0.00909691875" iyz="0" izz="0.0067698"/>
    </inertial>
    <visual name="shoulder_link_visual_0">
      <origin xyz="0 0 -0.0075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.135"/></geometry>
      <material name="blue"/>
    </visual>
    <collision name="shoulder_link_collision_0">
      <origin xyz="0 0 -0.0075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.135"/></geometry>
    </collision>
  </link>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="-0.1827414158 0 0.12" rpy="0 0 0"/>
      <mass value="8.058"/>
      <inertia ixx="0.01176267202" ixy="0" ixz="0" iyy="0.2233205185" iyz="0" izz="0.2221940364"/>
    </inertial>
    <visual name="upper_arm_link_visual_0">
      <origin xyz="0 0 0.12" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="grey"/>
    </visual>
    <visual name="upper_arm_link_visual_1">
      <origin xyz="-0.2125 0 0.12" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.305"/></geometry>
      <material name="grey"/>
    </visual>
    <visual name="upper_arm_link_visual_2">
      <origin xyz="-0.425 0 0.12" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
      <material name="grey"/>
    </visual>
    <collision name="upper_arm_link_collision_0">
      <origin xyz="0 0 0.12" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
    </collision>
    <collision name="upper_arm_link_collision_1">
      <origin xyz="-0.2125 0 0.12" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.305"/></geometry>
    </collision>
    <collision name="upper_arm_link_collision_2">
      <origin xyz="-0.425 0 0.12" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
    </collision>
  </link>
  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.1914946763 0 0.02751366641" rpy="0 0 0"/>
      <mass value="2.846"/>
      <inertia ixx="0.00257753591" ixy="0" ixz="0.00143582473" iyy="0.06116029998" iyz="0" izz="0.06103012156"/>
    </inertial>
    <visual name="forearm_link_visual_0">
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.07"/></geometry>
      <material name="grey"/>
    </visual>
    <visual name="forearm_link_visual_1">
      <origin xyz="-0.1985 0 0.025" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.038" length="0.297"/></geometry>
      <material name="grey"/>
    </visual>
    <visual name="forearm_link_visual_2">
      <origin xyz="-0.3922 0 0.0375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.095"/></geometry>
      <material name="grey"/>
    </visual>
    <collision name="forearm_link_collision_0">
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.07"/></geometry>
    </collision>
    <collision name="forearm_link_collision_1">
      <origin xyz="-0.1985 0 0.025" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.038" length="0.297"/></geometry>
    </collision>
    <collision name="forearm_link_collision_2">
      <origin xyz="-0.3922 0 0.0375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.095"/></geometry>
    </collision>
  </link>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 -0.009381107492 0" rpy="0 0 0"/>
      <mass value="1.37"/>
      <inertia ixx="0.001874383843" ixy="0" ixz="0" iyy="0.001509426507" iyz="0" izz="0.001691391783"/>
    </inertial>
    <visual name="wrist_1_link_visual_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.09"/></geometry>
      <material name="blue"/>
    </visual>
    <visual name="wrist_1_link_visual_1">
      <origin xyz="0 -0.045 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.03"/></geometry>
      <material name="blue"/>
    </visual>
    <collision name="wrist_1_link_collision_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.09"/></geometry>
    </collision>
    <collision name="wrist_1_link_collision_1">
      <origin xyz="0 -0.045 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.03"/></geometry>
    </collision>
  </link>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0.01581519734 0" rpy="0 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.002285524356" ixy="0" ixz="0" iyy="0.001437184886" iyz="0" izz="0.002121660699"/>
    </inertial>
    <visual name="wrist_2_link_visual_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.09"/></geometry>
      <material name="blue"/>
    </visual>
    <visual name="wrist_2_link_visual_1">
      <origin xyz="0 0.0625 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.042" length="0.035"/></geometry>
      <material name="blue"/>
    </visual>
    <collision name="wrist_2_link_collision_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.09"/></geometry>
    </collision>
    <collision name="wrist_2_link_collision_1">
      <origin xyz="0 0.0625 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.042" length="0.035"/></geometry>
    </collision>
  </link>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 -0.0098" rpy="0 0 0"/>
      <mass value="0.365"/>
      <inertia ixx="0.0001576848667" ixy="0" ixz="0" iyy="0.0001576848667" iyz="0" izz="0.000292"/>
    </inertial>
    <visual name="wrist_3_link_visual_0">
      <origin xyz="0 0 -0.0098" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.0196"/></geometry>
      <material name="grey"/>
    </visual>
    <collision name="wrist_3_link_collision_0">
      <origin xyz="0 0 -0.0098" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.0196"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.1625" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0.1333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 -0.0997 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0.0996 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <!-- flange (= UR tool0, = DH frame 6): z out of the flange face. -->
  <link name="flange"/>
  <joint name="flange_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <!-- Camera mount: bracket plate + post + camera housing, frame = flange. -->
  <link name="camera_bracket">
    <inertial>
      <origin xyz="0 -0.06186511473 0.02628959829" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="0.0001214703302" ixy="0" ixz="0" iyy="0.0001119758885" iyz="3.561790105e-05" izz="0.0001503513822"/>
    </inertial>
    <visual name="camera_bracket_visual_0">
      <origin xyz="0 -0.035 0.003" rpy="0 0 0"/>
      <geometry><box size="0.04 0.1 0.006"/></geometry>
      <material name="dark"/>
    </visual>
    <visual name="camera_bracket_visual_1">
      <origin xyz="0 -0.07 0.016" rpy="0 0 0"/>
      <geometry><box size="0.02 0.02 0.02"/></geometry>
      <material name="dark"/>
    </visual>
    <visual name="camera_bracket_visual_2">
      <origin xyz="0 -0.07217060222 0.03768990309" rpy="-0.17453292519943295 0 0"/>
      <geometry><box size="0.09 0.025 0.025"/></geometry>
      <material name="dark"/>
    </visual>
    <collision name="camera_bracket_collision_0">
      <origin xyz="0 -0.035 0.003" rpy="0 0 0"/>
      <geometry><box size="0.04 0.1 0.006"/></geometry>
    </collision>
    <collision name="camera_bracket_collision_1">
      <origin xyz="0 -0.07 0.016" rpy="0 0 0"/>
      <geometry><box size="0.02 0.02 0.02"/></geometry>
    </collision>
    <collision name="camera_bracket_collision_2">
      <origin xyz="0 -0.07217060222 0.03768990309" rpy="-0.17453292519943295 0 0"/>
      <geometry><box size="0.09 0.025 0.025"/></geometry>
    </collision>
  </link>
  <joint name="camera_bracket_joint" type="fixed">
    <parent link="flange"/>
    <child link="camera_bracket"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <!-- camera_optical: X right, Y down, Z forward (optical axis). Massless.
       X_FlangeCamera = RPY(-10 deg, 0, 0), p = (0, -0.07, 0.05) m. -->
  <link name="camera_optical"/>
  <joint name="camera_optical_joint" type="fixed">
    <parent link="camera_bracket"/>
    <child link="camera_optical"/>
    <origin xyz="0 -0.07 0.05" rpy="-0.17453292519943295 0 0"/>
  </joint>
  <transmission name="shoulder_pan_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder_pan_joint">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="shoulder_pan_motor">
      <mechanicalReduction>1</mechanicalReduction>
      <drake:controller_gains p="4000" d="200"/>
    </actuator>
  </transmission>
  <transmission name="shoulder_lift_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder_lift_joint">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="shoulder_lift_motor">
      <mechanicalReduction>1</mechanicalReduction>
      <drake:controller_gains p="4000" d="200"/>
    </actuator>
  </transmission>
  <transmission name="elbow_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="elbow_joint">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="elbow_motor">
      <mechanicalReduction>1</mechanicalReduction>
      <drake:controller_gains p="2000" d="100"/>
    </actuator>
  </transmission>
  <transmission name="wrist_1_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wrist_1_joint">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="wrist_1_motor">
      <mechanicalReduction>1</mechanicalReduction>
      <drake:controller_gains p="500" d="10"/>
    </actuator>
  </transmission>
  <transmission name="wrist_2_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wrist_2_joint">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="wrist_2_motor">
      <mechanicalReduction>1</mechanicalReduction>
      <drake:controller_gains p="500" d="10"/>
    </actuator>
  </transmission>
  <transmission name="wrist_3_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wrist_3_joint">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="wrist_3_motor">
      <mechanicalReduction>1</mechanicalReduction>
      <drake:controller_gains p="200" d="4"/>
    </actuator>
  </transmission>
</robot>
