<?xml version="1.0"?>
<!-- A 6-DoF arm with the kinematics, masses and joint limits of a UR5e (Universal Robots
     data sheet and DH parameters), primitive geometry, and a parallel-jaw gripper with two
     prismatic fingers (0 to 9 cm opening). Loaded by Drake and by pinocchio alike.
     Acceleration limits are not part of URDF; they are given as drake:acceleration. -->
<robot name="ur5e_gripper" xmlns:drake="http://drake.mit.edu">
  <material name="ur_grey"><color rgba="0.75 0.75 0.78 1"/></material>
  <material name="ur_blue"><color rgba="0.2 0.45 0.75 1"/></material>
  <material name="gripper_dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="finger_orange"><color rgba="0.95 0.55 0.1 1"/></material>
  <link name="base_link">
    <inertial><mass value="4.0"/><origin xyz="0 0 0.03"/><inertia ixx="0.00443" ixy="0" ixz="0" iyy="0.00443" iyz="0" izz="0.0072"/></inertial>
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.075" length="0.08"/></geometry><material name="ur_grey"/></visual>
  </link>
  <link name="shoulder_link">
    <inertial><mass value="3.761"/><origin xyz="0 0 0" rpy="0 0 0"/><inertia ixx="0.0104368" ixy="0" ixz="0" iyy="0.0104368" iyz="0" izz="0.0067698"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.15"/></geometry><material name="ur_blue"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.069"/></geometry><material name="ur_grey"/></visual>
  </link>
  <link name="upper_arm_link">
    <inertial><mass value="8.058"/><origin xyz="-0.2125 0 0.138" rpy="0 1.570796327 0"/><inertia ixx="0.127164" ixy="0" ixz="0" iyy="0.127164" iyz="0" izz="0.0117486"/></inertial>
    <visual><origin xyz="-0.2125 0 0.138" rpy="0 1.570796327 0"/><geometry><cylinder radius="0.054" length="0.425"/></geometry><material name="ur_grey"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.0621"/></geometry><material name="ur_grey"/></visual>
  </link>
  <link name="forearm_link">
    <inertial><mass value="2.846"/><origin xyz="-0.1961 0 0.007" rpy="0 1.570796327 0"/><inertia ixx="0.0378848" ixy="0" ixz="0" iyy="0.0378848" iyz="0" izz="0.00288157"/></inertial>
    <visual><origin xyz="-0.1961 0 0.007" rpy="0 1.570796327 0"/><geometry><cylinder radius="0.045" length="0.392"/></geometry><material name="ur_blue"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.05175"/></geometry><material name="ur_grey"/></visual>
  </link>
  <link name="wrist_1_link">
    <inertial><mass value="1.37"/><origin xyz="0 0 0" rpy="0 0 0"/><inertia ixx="0.002192" ixy="0" ixz="0" iyy="0.002192" iyz="0" izz="0.001096"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.12"/></geometry><material name="ur_grey"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.046"/></geometry><material name="ur_grey"/></visual>
  </link>
  <link name="wrist_2_link">
    <inertial><mass value="1.3"/><origin xyz="0 0 0" rpy="0 0 0"/><inertia ixx="0.00208" ixy="0" ixz="0" iyy="0.00208" iyz="0" izz="0.00104"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.12"/></geometry><material name="ur_blue"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.046"/></geometry><material name="ur_grey"/></visual>
  </link>
  <link name="wrist_3_link">
    <inertial><mass value="0.365"/><origin xyz="0 0 -0.02" rpy="0 0 0"/><inertia ixx="0.000194667" ixy="0" ixz="0" iyy="0.000194667" iyz="0" izz="0.000292"/></inertial>
    <visual><origin xyz="0 0 -0.02" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.04"/></geometry><material name="ur_grey"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.046"/></geometry><material name="ur_grey"/></visual>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/><child link="shoulder_link"/><origin xyz="0 0 0.1625" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150" velocity="3.14159" drake:acceleration="8.0"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/><origin xyz="0 0 0" rpy="1.570796327 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150" velocity="3.14159" drake:acceleration="8.0"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/><origin xyz="-0.425 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.141592654" upper="3.141592654" effort="150" velocity="3.14159" drake:acceleration="8.0"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/><origin xyz="-0.3922 0 0.1333" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.14159" drake:acceleration="12.0"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/><origin xyz="0 -0.0997 0" rpy="1.570796327 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.14159" drake:acceleration="12.0"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/><origin xyz="0 0.0996 0" rpy="1.570796327 3.141592654 3.141592654"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.14159" drake:acceleration="12.0"/>
  </joint>
  <!-- The gripper: palm on the flange (wrist_3_link, +z points out of the flange). -->
  <link name="gripper_palm">
    <inertial><mass value="0.6"/><origin xyz="0 0 0.03"/><inertia ixx="0.00110" ixy="0" ixz="0" iyy="0.00030" iyz="0" izz="0.00110"/></inertial>
    <visual><origin xyz="0 0 0.015"/><geometry><cylinder radius="0.035" length="0.03"/></geometry><material name="gripper_dark"/></visual>
    <visual><origin xyz="0 0 0.045"/><geometry><box size="0.05 0.13 0.03"/></geometry><material name="gripper_dark"/></visual>
    <collision><origin xyz="0 0 0.045"/><geometry><box size="0.05 0.13 0.03"/></geometry><drake:proximity_properties><drake:compliant_hydroelastic/><drake:hydroelastic_modulus value="5e6"/><drake:hunt_crossley_dissipation value="3.0"/><drake:mu_dynamic value="1.0"/><drake:mu_static value="1.0"/></drake:proximity_properties></collision>
  </link>
  <joint name="gripper_mount" type="fixed"><parent link="wrist_3_link"/><child link="gripper_palm"/><origin xyz="0 0 0"/></joint>
  <link name="left_finger">
    <inertial><mass value="0.05"/><origin xyz="0 0 0.03"/><inertia ixx="1.6e-05" ixy="0" ixz="0" iyy="1.6e-05" iyz="0" izz="2.5e-06"/></inertial>
    <visual><origin xyz="0 0.006 0.03"/><geometry><box size="0.02 0.012 0.06"/></geometry><material name="finger_orange"/></visual>
    <collision><origin xyz="0 0.006 0.03"/><geometry><box size="0.02 0.012 0.06"/></geometry><drake:proximity_properties><drake:compliant_hydroelastic/><drake:hydroelastic_modulus value="5e6"/><drake:hunt_crossley_dissipation value="3.0"/><drake:mu_dynamic value="1.0"/><drake:mu_static value="1.0"/></drake:proximity_properties></collision>
  </link>
  <joint name="left_finger_joint" type="prismatic">
    <parent link="gripper_palm"/><child link="left_finger"/><origin xyz="0 0 0.06"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.045" effort="40" velocity="0.15" drake:acceleration="1.0"/>
  </joint>
  <link name="right_finger">
    <inertial><mass value="0.05"/><origin xyz="0 0 0.03"/><inertia ixx="1.6e-05" ixy="0" ixz="0" iyy="1.6e-05" iyz="0" izz="2.5e-06"/></inertial>
    <visual><origin xyz="0 -0.006 0.03"/><geometry><box size="0.02 0.012 0.06"/></geometry><material name="finger_orange"/></visual>
    <collision><origin xyz="0 -0.006 0.03"/><geometry><box size="0.02 0.012 0.06"/></geometry><drake:proximity_properties><drake:compliant_hydroelastic/><drake:hydroelastic_modulus value="5e6"/><drake:hunt_crossley_dissipation value="3.0"/><drake:mu_dynamic value="1.0"/><drake:mu_static value="1.0"/></drake:proximity_properties></collision>
  </link>
  <joint name="right_finger_joint" type="prismatic">
    <parent link="gripper_palm"/><child link="right_finger"/><origin xyz="0 0 0.06"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.045" effort="40" velocity="0.15" drake:acceleration="1.0"/>
  </joint>
  <!-- Tool centre point: between the finger pads, 1.5 cm behind the finger tips. -->
  <link name="tcp"/>
  <joint name="tcp_joint" type="fixed"><parent link="gripper_palm"/><child link="tcp"/><origin xyz="0 0 0.105"/></joint>
  <transmission type="SimpleTransmission" name="left_finger_trans"><actuator name="left_finger_motor"/><joint name="left_finger_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <transmission type="SimpleTransmission" name="right_finger_trans"><actuator name="right_finger_motor"/><joint name="right_finger_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <transmission type="SimpleTransmission" name="shoulder_pan_joint_trans"><actuator name="shoulder_pan_joint_motor"/><joint name="shoulder_pan_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <transmission type="SimpleTransmission" name="shoulder_lift_joint_trans"><actuator name="shoulder_lift_joint_motor"/><joint name="shoulder_lift_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <transmission type="SimpleTransmission" name="elbow_joint_trans"><actuator name="elbow_joint_motor"/><joint name="elbow_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <transmission type="SimpleTransmission" name="wrist_1_joint_trans"><actuator name="wrist_1_joint_motor"/><joint name="wrist_1_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <transmission type="SimpleTransmission" name="wrist_2_joint_trans"><actuator name="wrist_2_joint_motor"/><joint name="wrist_2_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <transmission type="SimpleTransmission" name="wrist_3_joint_trans"><actuator name="wrist_3_joint_motor"/><joint name="wrist_3_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
</robot>
