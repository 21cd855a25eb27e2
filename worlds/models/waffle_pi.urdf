<?xml version="1.0"?>
<!-- TurtleBot3 waffle_pi stand-in written for dlgp_cbf_ros from the published geometry:
     wheel radius 0.033 m, wheel separation 0.287 m, base collision box 0.266 x 0.266 x 0.094 m at
     x = -0.064, LDS-01 frame (base_scan) 0.132 m above the floor, and a VLP-16 puck on the top
     plate (optical centre 0.179 m). By default the simulator moves the base
     kinematically and this model is for the GUI and pybullet's reference ray tests (rays ignore
     the robot). The physics plant (world faults: {plant: physics}) drives the two continuous
     wheel joints with velocity motors: each wheel collides as a sphere of the wheel radius (one
     contact point under the axle; Bullet's cylinder-plane contact jumps between rim points and
     makes the speed jitter) with lateral friction 1.0, the caster as a frictionless sphere. -->
<robot name="turtlebot3_waffle_pi">
  <material name="body"><color rgba="0.3 0.3 0.3 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <link name="base_footprint">
    <inertial><mass value="0.001"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
  </link>
  <joint name="base_joint" type="fixed">
    <parent link="base_footprint"/><child link="base_link"/><origin xyz="0 0 0.010"/>
  </joint>
  <link name="base_link">
    <visual><origin xyz="-0.064 0 0.0470"/><geometry><box size="0.266 0.266 0.094"/></geometry><material name="body"/></visual>
    <collision><origin xyz="-0.064 0 0.0470"/><geometry><box size="0.266 0.266 0.094"/></geometry></collision>
    <inertial><origin xyz="-0.064 0 0.0470"/><mass value="1.3729"/><inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.005"/></inertial>
  </link>
  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/><child link="wheel_left_link"/><origin xyz="0 0.1435 0.023" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="wheel_left_link">
    <contact><lateral_friction value="1.0"/></contact>
    <visual><geometry><cylinder radius="0.033" length="0.018"/></geometry><material name="dark"/></visual>
    <collision><geometry><sphere radius="0.033"/></geometry></collision>
    <inertial><mass value="0.03"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/><child link="wheel_right_link"/><origin xyz="0 -0.1435 0.023" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="wheel_right_link">
    <contact><lateral_friction value="1.0"/></contact>
    <visual><geometry><cylinder radius="0.033" length="0.018"/></geometry><material name="dark"/></visual>
    <collision><geometry><sphere radius="0.033"/></geometry></collision>
    <inertial><mass value="0.03"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <joint name="caster_joint" type="fixed">
    <parent link="base_link"/><child link="caster_link"/><origin xyz="-0.177 0 -0.004"/>
  </joint>
  <link name="caster_link">
    <contact><lateral_friction value="0.0"/></contact>
    <collision><geometry><sphere radius="0.006"/></geometry></collision>
    <inertial><mass value="0.005"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial>
  </link>
  <joint name="scan_joint" type="fixed">
    <parent link="base_footprint"/><child link="base_scan"/><origin xyz="-0.064 0 0.132"/>
  </joint>
  <link name="base_scan">
    <visual><geometry><cylinder radius="0.035" length="0.02"/></geometry><material name="dark"/></visual>
    <inertial><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <joint name="velodyne_joint" type="fixed">
    <parent link="base_footprint"/><child link="velodyne"/><origin xyz="0 0 0.1768"/>
  </joint>
  <link name="velodyne">
    <visual><geometry><cylinder radius="0.0515" length="0.0717"/></geometry><material name="dark"/></visual>
    <inertial><mass value="0.83"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>
  </link>
</robot>
