# MPC-DCBF baseline (Jian et al.) as published: N = 24 steps (their N = 25 has a 25th step that
# enters no cost and no constraint), T = 0.1 s, gamma = 0.3, IPOPT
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
    mpc_horizon: 24
    mpc_time_step: 0.1
    mpc_gamma: 0.3
    mpc_safe_distance: 0.15   # TurtleBot3 Burger radius ~0.105 m + margin (Jackal used 0.5)
    mpc_max_obstacles: 8
    mpc_reference_spacing: 0.1
    mpc_max_iter: 2000
    # Reference path: goal = the straight start-goal line (Table I); planner = a path planned
    # on map_topic (launch_all --nominal planner; dlgp_cbf_ros/control/planner.py).
    nominal: goal
    map_topic: obstacle_memory
    map_timeout: 1.0
    occupied_threshold: 50
    footprint_radius: 0.124   # Burger; the launcher sets the world's robot model
    planner_margin: 0.1
    planner_clearance_distance: 0.3
    planner_period: 0.2
    planner_lookahead: 0.5
    planner_hysteresis: 0.25
    planner_route_tolerance: 0.0
    planner_own_cell_free: false
    # 0: movers stay in the map planned on (docs/controller.md, Movers); since 2026-12-25.
    planner_mover_speed: 0.0
    # No mover headway in this barrier, so no mover zones (docs/controller.md, Mover zones).
    planner_mover_headway: 0.0
    # The no-path stop beside a wall stays (docs/controller.md, Escape).
    planner_escape_beside_occupied: false
