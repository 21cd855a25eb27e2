# GP-CBF baseline (Keyumarsi et al., RA-L 2024) with its published parameters.
barrier_node:
  ros__parameters:
    barrier: gp_cbf
    gp_length_scale: 0.17
    # Noise variance sigma_y^2 = (1e-2)^2: the authors' code adds sigma_y**2 with sigma_y = 1e-2.
    gp_noise: 1.0e-4
    robot_radius: 0.1
    # Published QP row grad_h . u + gamma h - c >= 0: published here as dh_dt = -c.
    motion_bound: 0.4
    sensing_distance: 1.0
    d_sample: 0.05
    input_timeout: 0.5
    publish_field: false
