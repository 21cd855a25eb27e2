# MPC-DCBF baseline (Jian et al.) as published: N = 25, T = 0.1 s, gamma = 0.3, IPOPT
# max_iter 2000; v in [0.1, 1.2] and |w| <= 1.2 clipped to the robot limits (launcher preset).
# It consumes tracked_obstacles (ellipses) instead of barrier/constraint.
controller_node:
  ros__parameters:
    method: mpc_dcbf
    mode: goal
    max_linear_speed: 0.22
    min_linear_speed: -0.1
    max_angular_speed: 2.84
    goal_tolerance: 0.1
    control_period: 0.05
    odom_timeout: 0.5
    constraint_timeout: 0.5
    mpc_horizon: 25
    mpc_time_step: 0.1
    mpc_gamma: 0.3
    mpc_safe_distance: 0.15   # TurtleBot3 Burger radius ~0.105 m + margin (Jackal used 0.5)
    mpc_max_obstacles: 8
    mpc_reference_spacing: 0.1
    mpc_max_iter: 2000
