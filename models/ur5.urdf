<?xml version="1.0"?>
<!--
  UR5 with a two-finger parallel gripper (Robotiq 2F-140-like), written for clf.

  Kinematics: the published UR5 DH parameters
    d1 = 0.089159, a2 = -0.425, a3 = -0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823 (m),
    alpha = (pi/2, 0, 0, pi/2, -pi/2, 0).
  Every joint turns about its own z axis. Joint i's origin is Tx(a_{i-1}) Rx(alpha_{i-1}) Tz(d_i),
  which with Rz(theta_i) reproduces the standard DH product exactly, so wrist_3_link (and tool0)
  is UR's DH frame 6, the tool flange.

  base_link is ROS's base_link: z up, x from the base towards the workspace (and the camera);
  it is UR's DH base frame turned by pi about z (the rpy of shoulder_pan_joint). At theta = 0
  the arm stretches along +x and tool0 sits at (0.81725, 0.19145, -0.005491).

  Gripper: coupling and body on the flange; two fingers on prismatic joints along the flange's
  x axis, each 0..0.07 m from the centre (140 mm stroke); tool_h is the tool frame {H}: the
  centre between the finger pads, 0.225 m along the flange's z, x along the closing direction,
  z along the approach direction.

  Geometry primitives are sized like the real links (radii 0.075 .. 0.0375 m).
-->
<robot name="ur5_2f140">
  <material name="ur_grey"><color rgba="0.72 0.74 0.76 1"/></material>
  <material name="ur_blue"><color rgba="0.36 0.62 0.82 1"/></material>
  <material name="ur_dark"><color rgba="0.18 0.19 0.21 1"/></material>
  <material name="gripper_black"><color rgba="0.08 0.08 0.09 1"/></material>
  <material name="gripper_grey"><color rgba="0.42 0.43 0.45 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.043" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.086"/></geometry>
      <material name="ur_dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.043" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.086"/></geometry>
    </collision>
  </link>

  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.089159" rpy="0 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.15"/>
  </joint>

  <link name="shoulder_link">
    <visual>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
    </collision>
  </link>

  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.15"/>
  </joint>

  <link name="upper_arm_link">
    <!-- shoulder housing on the joint-2 axis -->
    <visual>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.15"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <!-- upper-arm tube from the shoulder to the elbow, 0.13585 m along the joint axis -->
    <visual>
      <origin xyz="-0.2125 0 0.13585" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.054" length="0.425"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <!-- elbow housing -->
    <visual>
      <origin xyz="-0.425 0 0.085" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.13"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="-0.2125 0 0.13585" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.06" length="0.545"/></geometry>
    </collision>
  </link>

  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150" velocity="3.15"/>
  </joint>

  <link name="forearm_link">
    <!-- forearm tube from the elbow to wrist 1, 0.01615 m along the joint axis -->
    <visual>
      <origin xyz="-0.196125 0 0.01615" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.39225"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="-0.39225 0 0.06" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.12"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.196125 0 0.01615" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.47"/></geometry>
    </collision>
  </link>

  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.39225 0 0.10915" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.2"/>
  </joint>

  <link name="wrist_1_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.09"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <visual>
      <origin xyz="0 -0.0473 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.034" length="0.0946"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <collision>
      <origin xyz="0 -0.0473 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.17"/></geometry>
    </collision>
  </link>

  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 -0.09465 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.2"/>
  </joint>

  <link name="wrist_2_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.09"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0.041 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.034" length="0.082"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0.041 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.16"/></geometry>
    </collision>
  </link>

  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0.0823 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.2"/>
  </joint>

  <link name="wrist_3_link">
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.04"/></geometry>
      <material name="ur_dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.04"/></geometry>
    </collision>
  </link>

  <joint name="flange_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool0"/>

  <!-- Two-finger gripper (Robotiq 2F-140-like) -->
  <joint name="gripper_coupling_joint" type="fixed">
    <parent link="tool0"/>
    <child link="gripper_base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="gripper_base_link">
    <visual>
      <origin xyz="0 0 0.0075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.015"/></geometry>
      <material name="gripper_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><box size="0.1 0.07 0.11"/></geometry>
      <material name="gripper_black"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.13" rpy="0 0 0"/>
      <geometry><box size="0.17 0.05 0.012"/></geometry>
      <material name="gripper_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><box size="0.17 0.07 0.13"/></geometry>
    </collision>
  </link>

  <!-- q = distance of each finger's inner face from the centre: 0 closed, 0.07 open -->
  <joint name="finger_left_joint" type="prismatic">
    <parent link="gripper_base_link"/>
    <child link="finger_left_link"/>
    <origin xyz="0 0 0.18" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.07" effort="125" velocity="0.1"/>
  </joint>
  <link name="finger_left_link">
    <visual>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.035 0.11"/></geometry>
      <material name="gripper_grey"/>
    </visual>
    <collision>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.035 0.11"/></geometry>
    </collision>
  </link>

  <joint name="finger_right_joint" type="prismatic">
    <parent link="gripper_base_link"/>
    <child link="finger_right_link"/>
    <origin xyz="0 0 0.18" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.07" effort="125" velocity="0.1"/>
    <mimic joint="finger_left_joint" multiplier="1" offset="0"/>
  </joint>
  <link name="finger_right_link">
    <visual>
      <origin xyz="-0.01 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.035 0.11"/></geometry>
      <material name="gripper_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.01 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.035 0.11"/></geometry>
    </collision>
  </link>

  <joint name="tool_h_joint" type="fixed">
    <parent link="gripper_base_link"/>
    <child link="tool_h"/>
    <origin xyz="0 0 0.225" rpy="0 0 0"/>
  </joint>
  <!-- {H}: the tool frame of the paper, between the finger pads -->
  <link name="tool_h"/>
</robot>
