# The same CBF-QP with the DLGP-CBF+ barrier (docs/barrier.md, DLGP-CBF+).
# Speed limits and nominal_speed are overwritten by the launcher from the world's robot preset;
# leading_point_distance and sync_mode come from common.yaml.
controller_node:
  ros__parameters:
    method: dlgp_cbf_plus
    mode: goal
    # h is a distance [m]: the leading point may close in on the margin at alpha_gain * h [m/s].
    # alpha_gain <= max_linear_accel / max_linear_speed (1.25 1/s for the paper preset) keeps
    # the braking this asks for within the robot's deceleration.
    alpha_gain: 1.0
    # Certify only commands the robot's acceleration limits reach by the next step (the
    # launcher sets max_linear_accel / max_angular_accel from the preset). Without it the QP
    # swings w between +-2.84 rad/s step to step near obstacles and the robot cannot follow:
    # 4 of the 8 at-fault collisions of the first random-world campaign (docs/experiment_and_campaigns.md).
    reachable_commands: true
    # Off: the barrier node's stop rows (config/barrier_dlgp_cbf_plus.yaml) evaluate the
    # barrier at the braking stop point itself. With true every row would be imposed at the
    # stop point to first order, h + v^2 / (2 max_linear_accel) min(0, grad h . e)
    # (docs/controller.md, The QP and the slack policy), the stop rows a second time.
    braking_distance: false
    slack_weight: 100.0
    # When the one-slack QP has to relax a row, solve again giving up moving away from an
    # obstacle before approaching any (docs/controller.md, The QP and the slack policy).
    # 10: an order of magnitude below slack_weight and above the deviation cost's slope
    # (about 2 |u - u_nom| <= 3.4 m/s); chosen before the campaign, the only value run.
    # 325 worlds against the one shared slack: success 256 -> 262, at fault 37 -> 36, not at
    # fault 26 -> 21 (not significant).
    retreat_weight: 10.0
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
    # margin); minimal_deviation is the QP of goal mode (may swerve).
    filter_policy: slow_down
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
    # The route being followed keeps cells with up to one cell less clearance than footprint +
    # margin, so a door the map's rounding closes every other replan is not left and retried in
    # turn (docs/controller.md, Route tolerance). DLGP-CBF+ only: for MPC-DCBF, whose barrier
    # has no walls, it turned a time limit into a wall contact (walls_0_000).
    planner_route_tolerance: 0.1
    # The robot's own cell is free for the planner (docs/controller.md, Own cell): a round
    # outline's cell stored under the robot left it without a path (corridors_0_040).
    planner_own_cell_free: true
    # 0: movers stay in the map planned on (docs/controller.md, Movers); since 2026-12-25.
    planner_mover_speed: 0.0
    # Routes keep out of the band the barrier's plus_mover_headway keeps the robot out of
    # (docs/controller.md, Mover zones; keep the two equal): 325 planner worlds 315 / 1 / 0 / 9
    # -> 324 / 0 / 0 / 1 (success / at fault / not at fault / time limit, 2026-12-25).
    planner_mover_headway: 1.0
    # A robot the filter let stop beside a wall plans its way out instead of having no path
    # (docs/controller.md, Escape): DLGP-CBF+ keeps off walls; for the paper's DLGP-CBF and
    # MPC-DCBF it turned time limits into wall contacts, so they keep the stop.
    planner_escape_beside_occupied: true
    # Stall report (no progress while the nominal asks for motion; the command is unchanged).
    stall_window: 3.0
    stall_progress_ratio: 0.1
    stall_min_nominal_speed: 0.02
    # Boundary following out of a go-to-goal deadlock at a static obstacle (docs/controller.md,
    # Stall escape). Off: it reaches the goal in the paper world and past thin walls, and
    # success 270 -> 277 of 325 worlds (p = 0.016), but walls and traps 13 -> 45 of 100 at the
    # cost of at-fault collisions 2 -> 10 (p = 0.008), driving into trap walls that the 0.9 m
    # blind zone hid (docs/experiment_and_campaigns.md, Stall escape).
    stall_escape: false
