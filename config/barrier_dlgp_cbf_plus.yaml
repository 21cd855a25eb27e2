# DLGP-CBF+ barrier node (docs/barrier.md, DLGP-CBF+): h = 0 at footprint_radius + safety_margin
# from the obstacle cells; h is in metres, |grad h| <= 1.
barrier_node:
  ros__parameters:
    barrier: dlgp_cbf_plus
    plus_length_scale: 0.01
    # The launcher overwrites footprint_radius with the world's robot model radius.
    footprint_radius: 0.124
    safety_margin: 0.1
    plus_nugget: 1.0e-6
    # Constraint rows: 1 = one barrier over all cells (a single QP row); K > 1 = one barrier
    # per obstacle cluster, the K with the smallest h as K rows (docs/barrier.md, Rows per
    # obstacle cluster). 4 rows with the controller's braking_distance: at-fault collisions 21 -> 15
    # on 100 random + 100 clutter worlds, 4 -> 1 with 150 ms command latency
    # (docs/experiment_and_campaigns.md, Campaign: DLGP-CBF+ rows per cluster and braking distance).
    plus_max_rows: 4
    # Rows for movers (docs/barrier.md): cells whose velocities differ by more than
    # plus_split_speed are never one cluster (a mover beside a static obstacle keeps its own
    # row); after the 4 nearest rows up to 4 closing ones are added, ranked by h + tau dh/dt,
    # and the 60 cells fitted are ranked by distance minus tau times the speed toward the robot
    # (tau = approach_horizon = 1 / alpha_gain of controller_dlgp_cbf_plus.yaml); every
    # cluster's h is lowered by plus_mover_headway times its speed. 450 go-to-goal worlds
    # (seed 0 all four families, seed 1 crowds and corridors): collisions 49 -> 29 (p = 0.009),
    # at fault 10 -> 10, success 392 -> 401 (docs/experiment_and_campaigns.md, Rows for movers).
    plus_split_speed: 0.05
    approach_horizon: 1.0
    plus_mover_headway: 1.0
    # The same rows at the robot centre too, written for the leading point velocity, keeping the
    # body disc off the cells (body_margin 0): the leading point rows alone let the flank or the
    # back of the robot reach an obstacle. At-fault collisions 30 -> 22 on 325 worlds
    # (docs/experiment_and_campaigns.md, Movers hidden in the blind zone and body rows).
    body_rows: true
    body_margin: 0.0
    # And the rows at the leading point's braking stop point for the odometry speed (the
    # launcher sets stop_deceleration to the preset's max_linear_accel), which replace the
    # controller's first-order braking_distance (off in controller_dlgp_cbf_plus.yaml): the
    # surface the robot would stop at is a row before it is the nearest to the leading point.
    # 325 worlds: at fault 22 -> 20, success 267 -> 270 (not significant; random 94 % -> 97 %
    # with 0 at fault); issue-14 faults at fault 1 / 1 / 0 / 0 -> 0 / 0 / 0 / 0
    # (docs/experiment_and_campaigns.md, Stop rows, measured).
    stop_rows: true
    # dh/dt of every row capped at 0: obstacle motion tightens a row, never relaxes it, so a
    # cluster whose centre moves as it changes shape (a mover leaving the static obstacle it
    # was clustered with) cannot let the robot advance on it. Straight driver, 60 worlds: at
    # fault 2 -> 0; 325 go-to-goal worlds: at fault 22 -> 24, success 276 -> 276 (not
    # significant) (docs/experiment_and_campaigns.md, Receding credit, measured).
    receding_credit: false
    # The 60 nearest cells, not voxel centroids: averaging cells into 0.2 m voxels moves the
    # points of a curved surface inside it by up to a few centimetres. 60 cells cover what the
    # fidelity benchmark's geometries show the robot (30 leave parts of a wall, a corner or a U
    # out of the fit); fit + evaluate cost about 0.14 ms at N = 60 (docs/barrier.md, Barrier fidelity).
    downsample_strategy: nearest
    voxel_size: 0.2
    max_points: 60
    input_timeout: 0.5
    publish_field: false
