# CBF-QP on the virtual leading point with the DLGP-CBF barrier (paper, sec. III-C and IV-A).
# Speed limits and nominal_speed are overwritten by the launcher from the world's robot preset;
# leading_point_distance and sync_mode come from common.yaml.
controller_node:
  ros__parameters:
    method: dlgp_cbf
    mode: goal
    alpha_gain: 0.2          # alpha(h) = 0.2 h, as in the paper
    slack_weight: 100.0
    retreat_weight: 0.0   # one shared slack, as published (docs/controller.md)
    max_linear_speed: 0.22
    min_linear_speed: -0.1
    max_angular_speed: 2.84
    nominal_speed: 0.2
    goal_tolerance: 0.1
    slowdown_distance: 0.5
    control_period: 0.05
    odom_timeout: 0.5
    constraint_timeout: 0.5
    cmd_in_timeout: 0.5
    # Filter mode: slow_down keeps the teleop direction and lowers the speed (stops at the
    # margin); minimal_deviation is the QP of goal mode (may swerve). The paper's barrier ships
    # with minimal_deviation: behind slow_down it drove into a wall at every speed of the
    # filter-mode benchmark (its h near a wall is not monotone in the distance), behind the QP
    # it swerved but hit nothing (docs/controller.md, Filter mode).
    filter_policy: minimal_deviation
    # Nominal command: goal = the paper's go-to-goal (Table I); planner = follow a path planned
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
    # Stall report (no progress while the nominal asks for motion; the command is unchanged).
    stall_window: 3.0
    stall_progress_ratio: 0.1
    stall_min_nominal_speed: 0.02
    # The paper's go-to-goal only reports a stall (docs/controller.md, Stall escape).
    stall_escape: false
