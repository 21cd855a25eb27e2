# CBF-QP on the virtual leading point with the DLGP-CBF barrier (paper, sec. III-C and IV-A).
# Speed limits and nominal_speed are overwritten by the launcher from the world's robot preset;
# leading_point_distance and sync_mode come from common.yaml.
controller_node:
  ros__parameters:
    method: dlgp_cbf
    mode: goal
    alpha_gain: 0.2          # alpha(h) = 0.2 h, as in the paper
    slack_weight: 100.0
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
