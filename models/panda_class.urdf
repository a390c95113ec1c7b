<?xml version="1.0"?>
<!-- GENERATED: see models/README.md. Panda-class 7-DoF arm (our own model, not
     Franka Emika's files): kinematics from the published modified-DH table of the
     Franka Emika Panda, its published joint position, velocity and effort limits,
     link masses from Gaz et al. 2019 (IEEE RA-L, dynamic identification), primitive
     geometry, inertias of uniform-density cylinders scaled to those masses.
     Units: m, kg, kg m^2, rad, rad/s, N m. -->
<robot name="panda_class" xmlns:drake="http://drake.mit.edu">
  <material name="white"><color rgba="0.92 0.92 0.93 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.17 1"/></material>
  <link name="panda_link0">
    <inertial>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.010975" ixy="0" ixz="0" iyy="0.010975" iyz="0" izz="0.01215"/>
    </inertial>
    <visual name="panda_link0_visual_0">
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.14"/></geometry>
      <material name="dark"/>
    </visual>
    <collision name="panda_link0_collision_0">
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.14"/></geometry>
    </collision>
  </link>
  <link name="panda_link1">
    <inertial>
      <origin xyz="0 0 -0.05950319489" rpy="0 0 0"/>
      <mass value="4.97"/>
      <inertia ixx="0.02721329185" ixy="0" ixz="0" iyy="0.02664166245" iyz="3.500220532e-20" izz="0.009517629393"/>
    </inertial>
    <visual name="panda_link1_visual_0">
      <origin xyz="0 0 -0.0965" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.193"/></geometry>
      <material name="white"/>
    </visual>
    <visual name="panda_link1_visual_1">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="white"/>
    </visual>
    <collision name="panda_link1_collision_0">
      <origin xyz="0 0 -0.0965" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.193"/></geometry>
    </collision>
    <collision name="panda_link1_collision_1">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint1" type="revolute">
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.175" effort="87"/>
  </joint>
  <link name="panda_link2">
    <inertial>
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <mass value="0.646"/>
      <inertia ixx="0.001938" ixy="0" ixz="0" iyy="0.0012597" iyz="5.933413742e-21" izz="0.0018411"/>
    </inertial>
    <visual name="panda_link2_visual_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="white"/>
    </visual>
    <visual name="panda_link2_visual_1">
      <origin xyz="0 -0.06 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="white"/>
    </visual>
    <collision name="panda_link2_collision_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
    </collision>
    <collision name="panda_link2_collision_1">
      <origin xyz="0 -0.06 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint2" type="revolute">
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" velocity="2.175" effort="87"/>
  </joint>
  <link name="panda_link3">
    <inertial>
      <origin xyz="0.02889256588 0 -0.05555905512" rpy="0 0 0"/>
      <mass value="3.23"/>
      <inertia ixx="0.01731945104" ixy="0" ixz="-0.005184937023" iyy="0.02116284158" iyz="1.332955892e-20" izz="0.009550100174"/>
    </inertial>
    <visual name="panda_link3_visual_0">
      <origin xyz="0 0 -0.098" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.196"/></geometry>
      <material name="white"/>
    </visual>
    <visual name="panda_link3_visual_1">
      <origin xyz="0.04125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.0825"/></geometry>
      <material name="white"/>
    </visual>
    <visual name="panda_link3_visual_2">
      <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.11"/></geometry>
      <material name="white"/>
    </visual>
    <collision name="panda_link3_collision_0">
      <origin xyz="0 0 -0.098" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.196"/></geometry>
    </collision>
    <collision name="panda_link3_collision_1">
      <origin xyz="0.04125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.0825"/></geometry>
    </collision>
    <collision name="panda_link3_collision_2">
      <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.11"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint3" type="revolute">
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.175" effort="87"/>
  </joint>
  <link name="panda_link4">
    <inertial>
      <origin xyz="-0.04315679705 0.03077133479 0" rpy="0 0 0"/>
      <mass value="3.59"/>
      <inertia ixx="0.01188709807" ixy="0.004346207903" ixz="2.867773295e-21" iyy="0.009830321214" iyz="1.127380165e-19" izz="0.01622790734"/>
    </inertial>
    <visual name="panda_link4_visual_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.11"/></geometry>
      <material name="white"/>
    </visual>
    <visual name="panda_link4_visual_1">
      <origin xyz="-0.04125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.0825"/></geometry>
      <material name="white"/>
    </visual>
    <visual name="panda_link4_visual_2">
      <origin xyz="-0.0825 0.075 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.15"/></geometry>
      <material name="white"/>
    </visual>
    <collision name="panda_link4_collision_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.11"/></geometry>
    </collision>
    <collision name="panda_link4_collision_1">
      <origin xyz="-0.04125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.0825"/></geometry>
    </collision>
    <collision name="panda_link4_collision_2">
      <origin xyz="-0.0825 0.075 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.15"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint4" type="revolute">
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" velocity="2.175" effort="87"/>
  </joint>
  <link name="panda_link5">
    <inertial>
      <origin xyz="0 0 -0.0765910755" rpy="0 0 0"/>
      <mass value="1.23"/>
      <inertia ixx="0.008508022072" ixy="0" ixz="0" iyy="0.00841951962" iyz="5.419212238e-21" izz="0.001434770248"/>
    </inertial>
    <visual name="panda_link5_visual_0">
      <origin xyz="0 0 -0.117" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.234"/></geometry>
      <material name="white"/>
    </visual>
    <visual name="panda_link5_visual_1">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
      <material name="white"/>
    </visual>
    <collision name="panda_link5_collision_0">
      <origin xyz="0 0 -0.117" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.234"/></geometry>
    </collision>
    <collision name="panda_link5_collision_1">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint5" type="revolute">
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.61" effort="12"/>
  </joint>
  <link name="panda_link6">
    <inertial>
      <origin xyz="0.01831106959 0 0" rpy="0 0 0"/>
      <mass value="1.67"/>
      <inertia ixx="0.002125567706" ixy="0" ixz="-5.91879713e-21" iyy="0.003007783292" iyz="0" izz="0.002804655859"/>
    </inertial>
    <visual name="panda_link6_visual_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
      <material name="white"/>
    </visual>
    <visual name="panda_link6_visual_1">
      <origin xyz="0.044 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.088"/></geometry>
      <material name="white"/>
    </visual>
    <collision name="panda_link6_collision_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
    </collision>
    <collision name="panda_link6_collision_1">
      <origin xyz="0.044 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.088"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint6" type="revolute">
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" velocity="2.61" effort="12"/>
  </joint>
  <link name="panda_link7">
    <inertial>
      <origin xyz="0 0 0.0535" rpy="0 0 0"/>
      <mass value="0.735"/>
      <inertia ixx="0.001073345" ixy="0" ixz="0" iyy="0.001073345" iyz="0" izz="0.0007441875"/>
    </inertial>
    <visual name="panda_link7_visual_0">
      <origin xyz="0 0 0.0535" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.107"/></geometry>
      <material name="white"/>
    </visual>
    <collision name="panda_link7_collision_0">
      <origin xyz="0 0 0.0535" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.107"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint7" type="revolute">
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.61" effort="12"/>
  </joint>
  <!-- Flange: modified-DH frame 8 (d = 0.107 along joint 7's axis), z out of the flange. -->
  <link name="flange"/>
  <joint name="flange_joint" type="fixed">
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
    <parent link="panda_link7"/>
    <child link="flange"/>
  </joint>
  <transmission name="panda_joint1_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint1">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="panda_joint1_motor">
      <mechanicalReduction>1</mechanicalReduction>
      <drake:controller_gains p="2000" d="100"/>
    </actuator>
  </transmission>
  <transmission name="panda_joint2_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint2">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="panda_joint2_motor">
      <mechanicalReduction>1</mechanicalReduction>
      <drake:controller_gains p="2000" d="100"/>
    </actuator>
  </transmission>
  <transmission name="panda_joint3_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint3">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="panda_joint3_motor">
      <mechanicalReduction>1</mechanicalReduction>
      <drake:controller_gains p="1500" d="60"/>
    </actuator>
  </transmission>
  <transmission name="panda_joint4_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint4">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="panda_joint4_motor">
      <mechanicalReduction>1</mechanicalReduction>
      <drake:controller_gains p="1500" d="60"/>
    </actuator>
  </transmission>
  <transmission name="panda_joint5_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint5">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="panda_joint5_motor">
      <mechanicalReduction>1</mechanicalReduction>
      <drake:controller_gains p="200" d="5"/>
    </actuator>
  </transmission>
  <transmission name="panda_joint6_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint6">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="panda_joint6_motor">
      <mechanicalReduction>1</mechanicalReduction>
      <drake:controller_gains p="200" d="5"/>
    </actuator>
  </transmission>
  <transmission name="panda_joint7_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint7">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="panda_joint7_motor">
      <mechanicalReduction>1</mechanicalReduction>
      <drake:controller_gains p="100" d="2"/>
    </actuator>
  </transmission>
  <!-- No self-collision among the arm's links (their primitives overlap at the
       co-located joint axes); the arm still collides with the workcell. -->
  <drake:collision_filter_group name="panda_arm">
    <drake:member link="panda_link0"/>
    <drake:member link="panda_link1"/>
    <drake:member link="panda_link2"/>
    <drake:member link="panda_link3"/>
    <drake:member link="panda_link4"/>
    <drake:member link="panda_link5"/>
    <drake:member link="panda_link6"/>
    <drake:member link="panda_link7"/>
    <drake:member link="flange"/>
    <drake:ignored_collision_filter_group name="panda_arm"/>
  </drake:collision_filter_group>
</robot>
