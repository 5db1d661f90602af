<?xml version="1.0"?>
<!-- Franka Emika Panda with Franka Hand and a wrist-mounted RealSense D415, written for partgrasp.
     Kinematics: Franka's published modified-DH parameters and joint limits (see facts.md); effort and
     velocity limits from Franka's datasheet (87/12 N·m, 2.175/2.61 rad/s). Inertials: Gaz et al., IEEE RA-L 2019.
     Collision geometry: primitives (capsules for links, boxes for hand, fingers and pads). -->
<robot name="franka_panda">
  <link name="panda_link0">
    <inertial><origin xyz="-0.041018 -0.00014 0.049974" rpy="0 0 0"/><mass value="0.629769"/><inertia ixx="0.00315" iyy="0.00388" izz="0.004285" ixy="8.2904e-07" ixz="0.00015" iyz="8.2299e-06"/></inertial>
    <collision name="panda_link0_c0"><origin xyz="0 0 0.09" rpy="0 0 0"/><geometry><capsule radius="0.06" length="0.1"/></geometry></collision>
  </link>
  <joint name="panda_joint1" type="revolute"><parent link="panda_link0"/><child link="panda_link1"/><origin xyz="0 0 0.333" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/></joint>
  <link name="panda_link1">
    <inertial><origin xyz="0.003875 0.002081 -0.04762" rpy="0 0 0"/><mass value="4.970684"/><inertia ixx="0.70337" iyy="0.70661" izz="0.009117" ixy="-0.000139" ixz="0.006772" iyz="0.019169"/></inertial>
    <collision name="panda_link1_c0"><origin xyz="0 0 -0.095" rpy="0 0 0"/><geometry><capsule radius="0.06" length="0.07"/></geometry></collision>
  </link>
  <joint name="panda_joint2" type="revolute"><parent link="panda_link1"/><child link="panda_link2"/><origin xyz="0 0 0" rpy="-1.570796327 0 0"/><axis xyz="0 0 1"/><limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/></joint>
  <link name="panda_link2">
    <inertial><origin xyz="-0.003141 -0.02872 0.003495" rpy="0 0 0"/><mass value="0.646926"/><inertia ixx="0.007962" iyy="0.02811" izz="0.025995" ixy="-0.003925" ixz="0.010254" iyz="0.000704"/></inertial>
    <collision name="panda_link2_c0"><origin xyz="0 -0.06 0" rpy="1.570796327 0 0"/><geometry><capsule radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <joint name="panda_joint3" type="revolute"><parent link="panda_link2"/><child link="panda_link3"/><origin xyz="0 -0.316 0" rpy="1.570796327 0 0"/><axis xyz="0 0 1"/><limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/></joint>
  <link name="panda_link3">
    <inertial><origin xyz="0.027518 0.039252 -0.066502" rpy="0 0 0"/><mass value="3.228604"/><inertia ixx="0.037242" iyy="0.036155" izz="0.01083" ixy="-0.004761" ixz="-0.011396" iyz="-0.012805"/></inertial>
    <collision name="panda_link3_c0"><origin xyz="0 0 -0.08" rpy="0 0 0"/><geometry><capsule radius="0.06" length="0.06"/></geometry></collision>
    <collision name="panda_link3_c1"><origin xyz="0.04 0 0" rpy="0 1.570796327 0"/><geometry><capsule radius="0.055" length="0.04"/></geometry></collision>
  </link>
  <joint name="panda_joint4" type="revolute"><parent link="panda_link3"/><child link="panda_link4"/><origin xyz="0.0825 0 0" rpy="1.570796327 0 0"/><axis xyz="0 0 1"/><limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/></joint>
  <link name="panda_link4">
    <inertial><origin xyz="-0.05317 0.104419 0.027454" rpy="0 0 0"/><mass value="3.587895"/><inertia ixx="0.025853" iyy="0.019552" izz="0.028323" ixy="0.007796" ixz="-0.001332" iyz="0.008641"/></inertial>
    <collision name="panda_link4_c0"><origin xyz="-0.041 0.05 0" rpy="0 1.570796327 2.260596372"/><geometry><capsule radius="0.055" length="0.13"/></geometry></collision>
  </link>
  <joint name="panda_joint5" type="revolute"><parent link="panda_link4"/><child link="panda_link5"/><origin xyz="-0.0825 0.384 0" rpy="-1.570796327 0 0"/><axis xyz="0 0 1"/><limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/></joint>
  <link name="panda_link5">
    <inertial><origin xyz="-0.011953 0.041065 -0.038437" rpy="0 0 0"/><mass value="1.225946"/><inertia ixx="0.035549" iyy="0.029474" izz="0.008627" ixy="-0.002117" ixz="-0.004037" iyz="0.000229"/></inertial>
    <collision name="panda_link5_c0"><origin xyz="0 0 -0.13" rpy="0 0 0"/><geometry><capsule radius="0.05" length="0.16"/></geometry></collision>
  </link>
  <joint name="panda_joint6" type="revolute"><parent link="panda_link5"/><child link="panda_link6"/><origin xyz="0 0 0" rpy="1.570796327 0 0"/><axis xyz="0 0 1"/><limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/></joint>
  <link name="panda_link6">
    <inertial><origin xyz="0.060149 -0.014117 -0.010517" rpy="0 0 0"/><mass value="1.666555"/><inertia ixx="0.001964" iyy="0.004354" izz="0.005433" ixy="0.000109" ixz="-0.001158" iyz="0.000341"/></inertial>
    <collision name="panda_link6_c0"><origin xyz="0.044 0 -0.01" rpy="0 1.570796327 0"/><geometry><capsule radius="0.045" length="0.088"/></geometry></collision>
  </link>
  <joint name="panda_joint7" type="revolute"><parent link="panda_link6"/><child link="panda_link7"/><origin xyz="0.088 0 0" rpy="1.570796327 0 0"/><axis xyz="0 0 1"/><limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/></joint>
  <link name="panda_link7">
    <inertial><origin xyz="0.010517 -0.004252 0.061597" rpy="0 0 0"/><mass value="0.735522"/><inertia ixx="0.012516" iyy="0.010027" izz="0.004815" ixy="-0.000428" ixz="-0.001196" iyz="-0.000741"/></inertial>
    <collision name="panda_link7_c0"><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><capsule radius="0.045" length="0.06"/></geometry></collision>
  </link>
  <!-- Flange: d = 0.107 m beyond joint 7 (DH table). -->
  <link name="panda_link8">
  </link>
  <joint name="panda_joint8" type="fixed"><parent link="panda_link7"/><child link="panda_link8"/><origin xyz="0 0 0.107" rpy="0 0 0"/></joint>
  <!-- Franka Hand, rotated -pi/4 about the flange z; 0.73 kg (Menagerie); body outline estimated from the hand drawing. -->
  <link name="panda_hand">
    <inertial><origin xyz="-0.01 0 0.03" rpy="0 0 0"/><mass value="0.73"/><inertia ixx="0.001" iyy="0.0025" izz="0.0017" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="hand_body"><origin xyz="0 0 0.033" rpy="0 0 0"/><geometry><box size="0.06 0.2 0.05"/></geometry></collision>
    <collision name="hand_mount"><origin xyz="0 0 0.004" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.008"/></geometry></collision>
  </link>
  <joint name="panda_hand_joint" type="fixed"><parent link="panda_link8"/><child link="panda_hand"/><origin xyz="0 0 0" rpy="0 0 -0.7853981634"/></joint>
  <link name="panda_leftfinger">
    <inertial><origin xyz="0 0.01 0.03" rpy="0 0 0"/><mass value="0.015"/><inertia ixx="2.375e-06" iyy="2.375e-06" izz="7.5e-07" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="pad"><origin xyz="0 0.004 0.044" rpy="0 0 0"/><geometry><box size="0.017 0.008 0.018"/></geometry></collision>
    <collision name="finger_body"><origin xyz="0 0.014 0.027" rpy="0 0 0"/><geometry><box size="0.021 0.012 0.054"/></geometry></collision>
  </link>
  <link name="panda_rightfinger">
    <inertial><origin xyz="0 0.01 0.03" rpy="0 0 0"/><mass value="0.015"/><inertia ixx="2.375e-06" iyy="2.375e-06" izz="7.5e-07" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="pad"><origin xyz="0 0.004 0.044" rpy="0 0 0"/><geometry><box size="0.017 0.008 0.018"/></geometry></collision>
    <collision name="finger_body"><origin xyz="0 0.014 0.027" rpy="0 0 0"/><geometry><box size="0.021 0.012 0.054"/></geometry></collision>
  </link>
  <!-- Continuous grasp force 70 N (Franka Hand datasheet) is the finger effort limit. -->
  <joint name="panda_finger_joint1" type="prismatic"><parent link="panda_hand"/><child link="panda_leftfinger"/><origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="70" velocity="0.2"/></joint>
  <joint name="panda_finger_joint2" type="prismatic"><parent link="panda_hand"/><child link="panda_rightfinger"/><origin xyz="0 0 0.0584" rpy="0 0 3.1415926536"/><axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="70" velocity="0.2"/><mimic joint="panda_finger_joint1"/></joint>
  <!-- Intel RealSense D415 on the hand's side: housing 99 x 23 x 20 mm, 72 g (Intel D400 datasheet). -->
  <link name="d415_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.072"/><inertia ixx="6.18e-05" iyy="5.6e-06" izz="6.2e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="d415_housing"><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.023 0.099 0.02"/></geometry></collision>
  </link>
  <joint name="d415_joint" type="fixed"><parent link="panda_hand"/><child link="d415_link"/><origin xyz="0.0575 0 0.03" rpy="0 0 0"/></joint>
  <!-- Depth optical frame = left imager (z forward, x right, y down); imagers 55 mm apart about the housing centre, 0.5 mm proud of the housing front. -->
  <link name="d415_depth_optical_frame">
  </link>
  <joint name="d415_optical_joint" type="fixed"><parent link="d415_link"/><child link="d415_depth_optical_frame"/><origin xyz="0 -0.0275 0.0105" rpy="0 0 1.5707963268"/></joint>
</robot>
