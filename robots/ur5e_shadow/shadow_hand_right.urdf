<?xml version="1.0"?>
<!-- Shadow Dexterous Hand (E series, right), written from Shadow's published kinematics (facts.md):
     24 joints, 20 actuated; in the palm frame z runs from the wrist toward the fingertips, x toward the
     first finger, and the fingers flex toward -y (the palm side).
       Wrist: WRJ2 0.213 m up the forearm (0.01 m lateral), about y, -30 .. +10 deg; the palm 0.034 m
       further; WRJ1 about x, -40 .. +28 deg.
       FF/MF/RF knuckles at (0.033, 0, 0.095), (0.011, 0, 0.099), (-0.011, 0, 0.095); LF metacarpal at
       (-0.033, 0, 0.0207), LFJ5 about (0.5736, 0, 0.8192), 0 .. 45 deg, its knuckle 0.0658 m further.
       Each finger: J4 abduction +/-20 deg; J3 -15 .. 90 deg; J2 and J1 0 .. 90 deg, J1 coupled to J2
       (one tendon drives J1 + J2: a URDF mimic, multiplier 1); phalanges 0.045, 0.025, 0.026 m.
       Thumb base (0.034, -0.0086, 0.029) tilted 45 deg about y; THJ5 about -z +/-60 deg; THJ4 0 .. 70 deg;
       proximal 0.038 m; THJ3 +/-12 deg; THJ2 +/-40 deg; middle 0.032 m; THJ1 -15 .. 90 deg; distal 0.0275 m.
     Masses: 4.0 kg in all against the published "about 4.2 kg with the forearm", split as forearm 3.2 kg, wrist
     0.1 kg, palm 0.3 kg and the phalanges in proportion to their volume (our split; inertias of solid
     boxes and cylinders of the collision outlines). Efforts (N m) as the force ranges of MuJoCo Menagerie's
     Shadow Hand E3M5 (right_hand.xml): every finger joint 1 (on MuJoCo the J1 + J2 tendon's limit), THJ5 3,
     THJ4 2, THJ3 / THJ2 / THJ1 1, WRJ2 10, WRJ1 5.
     Collision geometry: primitives, as in the published model: capsules for the phalanges, boxes for
     the palm and wrist, a cylinder for the forearm. -->
<robot name="shadow_hand_right">
  <link name="forearm">
    <inertial><origin xyz="0 0 0.1"/><mass value="3.2"/><inertia ixx="0.0122867" iyy="0.0122867" izz="0.00324" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="forearm"><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.045" length="0.2"/></geometry></collision>
  </link>
  <joint name="WRJ2" type="revolute">
    <parent link="forearm"/><child link="wrist"/>
    <origin xyz="0 -0.010 0.213" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.523599" upper="0.174533" effort="10" velocity="2.0"/>
  </joint>
  <link name="wrist">
    <inertial><origin xyz="0 0 0.017"/><mass value="0.1"/><inertia ixx="1.44333e-05" iyy="1.71333e-05" izz="1.23e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="wrist"><origin xyz="0 0 0.017"/><geometry><box size="0.03 0.024 0.034"/></geometry></collision>
  </link>
  <joint name="WRJ1" type="revolute">
    <parent link="wrist"/><child link="palm"/>
    <origin xyz="0 0 0.034" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.698132" upper="0.488692" effort="5" velocity="2.0"/>
  </joint>
  <link name="palm">
    <inertial><origin xyz="0 0 0.045"/><mass value="0.3"/><inertia ixx="0.0002146" iyy="0.0003874" izz="0.000197" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="palm"><origin xyz="0 0 0.045"/><geometry><box size="0.086 0.022 0.09"/></geometry></collision>
  </link>
  <joint name="FFJ4" type="revolute">
    <parent link="palm"/><child link="FF_knuckle"/>
    <origin xyz="0.033 0 0.095" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-0.349066" upper="0.349066" effort="1.0" velocity="2.0"/>
  </joint>
  <link name="FF_knuckle">
    <inertial><origin xyz="0 0 0"/><mass value="0.008"/><inertia ixx="2e-07" iyy="2e-07" izz="2e-07" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="FFJ3" type="revolute">
    <parent link="FF_knuckle"/><child link="FF_proximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.261799" upper="1.5708" effort="1.0" velocity="2.0"/>
  </joint>
  <link name="FF_proximal">
    <inertial><origin xyz="0 0 0.0225"/><mass value="0.03"/><inertia ixx="5.73937e-06" iyy="5.73937e-06" izz="1.35375e-06" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="FF_proximal"><origin xyz="0 0 0.0225"/><geometry><capsule radius="0.0095" length="0.045"/></geometry></collision>
  </link>
  <joint name="FFJ2" type="revolute">
    <parent link="FF_proximal"/><child link="FF_middle"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1.5708" effort="1.0" velocity="2.0"/>
  </joint>
  <link name="FF_middle">
    <inertial><origin xyz="0 0 0.0125"/><mass value="0.017"/><inertia ixx="1.26898e-06" iyy="1.26898e-06" izz="7.67125e-07" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="FF_middle"><origin xyz="0 0 0.0125"/><geometry><capsule radius="0.0095" length="0.025"/></geometry></collision>
  </link>
  <joint name="FFJ1" type="revolute">
    <parent link="FF_middle"/><child link="FF_distal"/>
    <origin xyz="0 0 0.025" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1.5708" effort="1.0" velocity="2.0"/>
    <mimic joint="FFJ2" multiplier="1" offset="0"/>
  </joint>
  <link name="FF_distal">
    <inertial><origin xyz="0 0 0.013"/><mass value="0.012"/><inertia ixx="9.19e-07" iyy="9.19e-07" izz="4.86e-07" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="FF_distal"><origin xyz="0 0 0.013"/><geometry><capsule radius="0.009" length="0.026"/></geometry></collision>
  </link>
  <joint name="MFJ4" type="revolute">
    <parent link="palm"/><child link="MF_knuckle"/>
    <origin xyz="0.011 0 0.099" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-0.349066" upper="0.349066" effort="1.0" velocity="2.0"/>
  </joint>
  <link name="MF_knuckle">
    <inertial><origin xyz="0 0 0"/><mass value="0.008"/><inertia ixx="2e-07" iyy="2e-07" izz="2e-07" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="MFJ3" type="revolute">
    <parent link="MF_knuckle"/><child link="MF_proximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.261799" upper="1.5708" effort="1.0" velocity="2.0"/>
  </joint>
  <link name="MF_proximal">
    <inertial><origin xyz="0 0 0.0225"/><mass value="0.03"/><inertia ixx="5.73937e-06" iyy="5.73937e-06" izz="1.35375e-06" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="MF_proximal"><origin xyz="0 0 0.0225"/><geometry><capsule radius="0.0095" length="0.045"/></geometry></collision>
  </link>
  <joint name="MFJ2" type="revolute">
    <parent link="MF_proximal"/><child link="MF_middle"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1.5708" effort="1.0" velocity="2.0"/>
  </joint>
  <link name="MF_middle">
    <inertial><origin xyz="0 0 0.0125"/><mass value="0.017"/><inertia ixx="1.26898e-06" iyy="1.26898e-06" izz="7.67125e-07" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="MF_middle"><origin xyz="0 0 0.0125"/><geometry><capsule radius="0.0095" length="0.025"/></geometry></collision>
  </link>
  <joint name="MFJ1" type="revolute">
    <parent link="MF_middle"/><child link="MF_distal"/>
    <origin xyz="0 0 0.025" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1.5708" effort="1.0" velocity="2.0"/>
    <mimic joint="MFJ2" multiplier="1" offset="0"/>
  </joint>
  <link name="MF_distal">
    <inertial><origin xyz="0 0 0.013"/><mass value="0.012"/><inertia ixx="9.19e-07" iyy="9.19e-07" izz="4.86e-07" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="MF_distal"><origin xyz="0 0 0.013"/><geometry><capsule radius="0.009" length="0.026"/></geometry></collision>
  </link>
  <!-- The ring and little fingers spread the other way: +y, as MuJoCo Menagerie's E3M5 right_hand.xml
       overrides the knuckle axis for RFJ4 (tests/shadow_hand.rs compares the fingertips). -->
  <joint name="RFJ4" type="revolute">
    <parent link="palm"/><child link="RF_knuckle"/>
    <origin xyz="-0.011 0 0.095" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.349066" upper="0.349066" effort="1.0" velocity="2.0"/>
  </joint>
  <link name="RF_knuckle">
    <inertial><origin xyz="0 0 0"/><mass value="0.008"/><inertia ixx="2e-07" iyy="2e-07" izz="2e-07" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="RFJ3" type="revolute">
    <parent link="RF_knuckle"/><child link="RF_proximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.261799" upper="1.5708" effort="1.0" velocity="2.0"/>
  </joint>
  <link name="RF_proximal">
    <inertial><origin xyz="0 0 0.0225"/><mass value="0.03"/><inertia ixx="5.73937e-06" iyy="5.73937e-06" izz="1.35375e-06" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="RF_proximal"><origin xyz="0 0 0.0225"/><geometry><capsule radius="0.0095" length="0.045"/></geometry></collision>
  </link>
  <joint name="RFJ2" type="revolute">
    <parent link="RF_proximal"/><child link="RF_middle"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1.5708" effort="1.0" velocity="2.0"/>
  </joint>
  <link name="RF_middle">
    <inertial><origin xyz="0 0 0.0125"/><mass value="0.017"/><inertia ixx="1.26898e-06" iyy="1.26898e-06" izz="7.67125e-07" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="RF_middle"><origin xyz="0 0 0.0125"/><geometry><capsule radius="0.0095" length="0.025"/></geometry></collision>
  </link>
  <joint name="RFJ1" type="revolute">
    <parent link="RF_middle"/><child link="RF_distal"/>
    <origin xyz="0 0 0.025" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1.5708" effort="1.0" velocity="2.0"/>
    <mimic joint="RFJ2" multiplier="1" offset="0"/>
  </joint>
  <link name="RF_distal">
    <inertial><origin xyz="0 0 0.013"/><mass value="0.012"/><inertia ixx="9.19e-07" iyy="9.19e-07" izz="4.86e-07" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="RF_distal"><origin xyz="0 0 0.013"/><geometry><capsule radius="0.009" length="0.026"/></geometry></collision>
  </link>
  <joint name="LFJ5" type="revolute">
    <parent link="palm"/><child link="LF_metacarpal"/>
    <origin xyz="-0.033 0 0.0207" rpy="0 0 0"/><axis xyz="0.5736 0 0.8192"/>
    <limit lower="0" upper="0.785398" effort="1.0" velocity="2.0"/>
  </joint>
  <link name="LF_metacarpal">
    <inertial><origin xyz="0 0 0.033"/><mass value="0.03"/><inertia ixx="1.189e-05" iyy="1.189e-05" izz="2e-06" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <!-- The ring and little fingers spread the other way: +y, as MuJoCo Menagerie's E3M5 right_hand.xml
       overrides the knuckle axis for LFJ4 (tests/shadow_hand.rs compares the fingertips). -->
  <joint name="LFJ4" type="revolute">
    <parent link="LF_metacarpal"/><child link="LF_knuckle"/>
    <origin xyz="0 0 0.0658" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.349066" upper="0.349066" effort="1.0" velocity="2.0"/>
  </joint>
  <link name="LF_knuckle">
    <inertial><origin xyz="0 0 0"/><mass value="0.008"/><inertia ixx="2e-07" iyy="2e-07" izz="2e-07" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="LFJ3" type="revolute">
    <parent link="LF_knuckle"/><child link="LF_proximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.261799" upper="1.5708" effort="1.0" velocity="2.0"/>
  </joint>
  <link name="LF_proximal">
    <inertial><origin xyz="0 0 0.0225"/><mass value="0.03"/><inertia ixx="5.73937e-06" iyy="5.73937e-06" izz="1.35375e-06" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="LF_proximal"><origin xyz="0 0 0.0225"/><geometry><capsule radius="0.0095" length="0.045"/></geometry></collision>
  </link>
  <joint name="LFJ2" type="revolute">
    <parent link="LF_proximal"/><child link="LF_middle"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1.5708" effort="1.0" velocity="2.0"/>
  </joint>
  <link name="LF_middle">
    <inertial><origin xyz="0 0 0.0125"/><mass value="0.017"/><inertia ixx="1.26898e-06" iyy="1.26898e-06" izz="7.67125e-07" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="LF_middle"><origin xyz="0 0 0.0125"/><geometry><capsule radius="0.0095" length="0.025"/></geometry></collision>
  </link>
  <joint name="LFJ1" type="revolute">
    <parent link="LF_middle"/><child link="LF_distal"/>
    <origin xyz="0 0 0.025" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1.5708" effort="1.0" velocity="2.0"/>
    <mimic joint="LFJ2" multiplier="1" offset="0"/>
  </joint>
  <link name="LF_distal">
    <inertial><origin xyz="0 0 0.013"/><mass value="0.012"/><inertia ixx="9.19e-07" iyy="9.19e-07" izz="4.86e-07" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="LF_distal"><origin xyz="0 0 0.013"/><geometry><capsule radius="0.009" length="0.026"/></geometry></collision>
  </link>
  <joint name="thumb_base_joint" type="fixed">
    <parent link="palm"/><child link="TH_base"/>
    <origin xyz="0.034 -0.0086 0.029" rpy="0 0.785398 0"/>
  </joint>
  <link name="TH_base">
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="4e-07" iyy="4e-07" izz="4e-07" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="THJ5" type="revolute">
    <parent link="TH_base"/><child link="TH_hub"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 -1"/>
    <limit lower="-1.0472" upper="1.0472" effort="3" velocity="2.0"/>
  </joint>
  <link name="TH_hub">
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="4e-07" iyy="4e-07" izz="4e-07" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="THJ4" type="revolute">
    <parent link="TH_hub"/><child link="TH_proximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1.22173" effort="2" velocity="2.0"/>
  </joint>
  <link name="TH_proximal">
    <inertial><origin xyz="0 0 0.019"/><mass value="0.035"/><inertia ixx="5.27042e-06" iyy="5.27042e-06" izz="2.1175e-06" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="TH_proximal"><origin xyz="0 0 0.019"/><geometry><capsule radius="0.011" length="0.038"/></geometry></collision>
  </link>
  <joint name="THJ3" type="revolute">
    <parent link="TH_proximal"/><child link="TH_hub2"/>
    <origin xyz="0 0 0.038" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.20944" upper="0.20944" effort="1" velocity="2.0"/>
  </joint>
  <link name="TH_hub2">
    <inertial><origin xyz="0 0 0"/><mass value="0.005"/><inertia ixx="2e-07" iyy="2e-07" izz="2e-07" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="THJ2" type="revolute">
    <parent link="TH_hub2"/><child link="TH_middle"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-0.698132" upper="0.698132" effort="1" velocity="2.0"/>
  </joint>
  <link name="TH_middle">
    <inertial><origin xyz="0 0 0.016"/><mass value="0.025"/><inertia ixx="2.75833e-06" iyy="2.75833e-06" izz="1.25e-06" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="TH_middle"><origin xyz="0 0 0.016"/><geometry><capsule radius="0.01" length="0.032"/></geometry></collision>
  </link>
  <joint name="THJ1" type="revolute">
    <parent link="TH_middle"/><child link="TH_distal"/>
    <origin xyz="0 0 0.032" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-0.261799" upper="1.5708" effort="1" velocity="2.0"/>
  </joint>
  <link name="TH_distal">
    <inertial><origin xyz="0 0 0.01375"/><mass value="0.015"/><inertia ixx="1.28375e-06" iyy="1.28375e-06" izz="6.76875e-07" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="TH_distal"><origin xyz="0 0 0.01375"/><geometry><capsule radius="0.0095" length="0.0275"/></geometry></collision>
  </link>
</robot>
