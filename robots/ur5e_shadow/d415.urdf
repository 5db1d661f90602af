<?xml version="1.0"?>
<!-- Intel RealSense D415 camera: housing 99 x 23 x 20 mm, 72 g (Intel D400 series datasheet), as on the
     Franka (panda.urdf). The housing's +z is the view direction; the depth optical frame is the left
     imager (z forward, x right, y down), the imagers 55 mm apart about the housing centre, 0.5 mm proud
     of the housing front. Mounted by robot.toml's [[attach]]. -->
<robot name="d415">
  <link name="d415_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.072"/><inertia ixx="6.18e-05" iyy="5.6e-06" izz="6.2e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="d415_housing"><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.023 0.099 0.02"/></geometry></collision>
  </link>
  <joint name="d415_optical_joint" type="fixed"><parent link="d415_link"/><child link="d415_depth_optical_frame"/><origin xyz="0 -0.0275 0.0105" rpy="0 0 1.5707963268"/></joint>
  <link name="d415_depth_optical_frame">
  </link>
</robot>
