# Simulator node (dlgp_cbf_ros.nodes.sim_node); parameter meanings: docs/simulator.md.
sim_node:
  ros__parameters:
    world: paper
    mode: lockstep
    seed: 0
    gui: false
    stamped_cmd: false
    lockstep_timeout: 2.0
    startup_timeout: 10.0
    min_odom_subscribers: 1
    realtime_factor: 1.0
    cmd_timeout: 0.5
    publish_points: false
    odom_position_noise: 0.0
    odom_yaw_noise: 0.0
    odom_velocity_noise: 0.0
