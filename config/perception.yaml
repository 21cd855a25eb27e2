# Perception node parameters (paper section III-A; published MPC-DCBF values where given).
perception_node:
  ros__parameters:
    sync_mode: exact
    frame_id: odom
    resolution: 0.1
    grid_size: 12.0
    scan_offset_x: 0.0
    scan_offset_y: 0.0
    scan_offset_yaw: 0.0
    cluster_eps: 0.5
    cluster_min_samples: 4
    max_cluster_extent: 3.0
    max_cluster_cells: 500
    # Two tracked obstacles in one DBSCAN cluster, one moving, are split between their tracks
    # (docs/perception.md, Two tracked obstacles in one cluster; false: as published).
    split_shared_clusters: true
    split_round_parts: false
    max_frame_gap: 1.0
    min_semi_axis: 0.05
    shape_aware_centres: true
    circle_max_radius: 1.0
    circle_max_rms: 0.02
    circle_min_points: 6
    gate_distance: 1.0
    gate_mahalanobis: 3.72
    unpaired_cost: 0.0
    # A moving track once fitted as a circle takes no measurement whose major semi-axis exceeds
    # its own by more than 0.25 m: the mover merged with what it passes (docs/perception.md,
    # The gate for round tracks only): DLGP-CBF+ collisions 42 -> 37 over 700 runs (seed 0:
    # 25 -> 20, seed 1: 17 -> 17; within noise); the 320 family runs of the other methods the
    # same (2026-12-25).
    gate_max_growth: 0.25
    gate_round_tracks_only: true
    occluded_constant_velocity: false
    confirm_hits: 3
    max_misses: 5
    max_tracks: 128
    velocity_significance: 2.5
    velocity_window: 1.0
    # A wall piece (never round, a >= 3 b) is reported with its velocity across it only: its
    # visible part slides along it (docs/perception.md, Velocity along a wall piece): DLGP-CBF+
    # outcomes the same or better, arrival shorter (2026-12-25).
    axial_velocity_elongation: 3.0
    jerk_noise_density: 0.05
    shape_noise_density: 0.01
    theta_noise_density: 0.1
    position_noise: 0.02
    axis_noise: 0.05
    theta_noise: 0.2
    initial_speed_std: 1.5
    initial_accel_std: 1.0
    pose_history: 2.0
    max_pose_extrapolation: 0.0
    odom_timeout: 0.5
    max_pending_scans: 5
    # Published cell points: the mean of the returns in each cell (the paper profile: centres).
    cell_points: mean_return
    # Obstacle memory (on: the safe choice; config/profile_paper.yaml turns it off for Table I).
    memory: true
    memory_timeout: 10.0
    memory_blind_timeout: 600.0
    memory_max_travel: 10.0
    memory_track_timeout: 2.0
    memory_track_max_std: 0.5
    # A coasting mover hidden in the blind zone is kept this long (docs/perception.md); 0: off.
    memory_blind_track_timeout: 20.0
    # Remember the whole outline of static circles (docs/perception.md, Round outlines): with
    # DLGP-CBF+ at-fault collisions 24 -> 17 of 325 worlds (static 10 -> 2); no measurable
    # change for the other methods (2026-12-24).
    memory_round_outlines: true
    # ... and of the round parts of a static cluster that is not one circle (docs/perception.md,
    # Round parts).
    memory_round_parts: false
    # Report a hidden mover's whole lane, not only its prediction (docs/perception.md, Hidden
    # lanes).
    memory_hidden_lanes: false
    footprint_radius: 0.124   # Burger; the launcher sets the world's robot model
    # A hidden mover's track takes no measurement of background cells (docs/perception.md).
    memory_hidden_skip_background: false
    memory_newcomer_cells: false
    # Report the unseen side of obstacles (cells beside them no scan proved free) as remembered
    # cells (docs/perception.md, Unobserved frontier): DLGP-CBF+ at-fault collisions 24 -> 14
    # of 325, static 10 -> 1, but success 276 -> 245 with the go-to-goal (it waits in front).
    memory_unobserved_frontier: false
    # ... only inside the minimum range, where no scan can prove a cell free any more
    # (docs/perception.md, Unobserved frontier).
    memory_frontier_blind_only: false
    # Follow a hidden round mover by its silhouette of too-close beams (docs/perception.md,
    # Silhouettes): with DLGP-CBF+ at-fault collisions 17 -> 8 of 325 worlds (movers 15 -> 4),
    # success 279 -> 289 (2026-12-24).
    memory_blind_silhouettes: true
    # ... and by the two edge returns of a run it cuts, straddling the minimum range
    # (docs/perception.md, Silhouettes).
    memory_cut_silhouettes: true
    memory_silhouette_peak_speed: false
    memory_silhouette_renews: false
    memory_hidden_needs_shadow: false
    # A blind cell whose beams all read too close (-inf) is seen on its bearing: turns do not
    # add to its travel (docs/perception.md, Too-close bearings).
    memory_too_close_bearings: true
    # A cell behind a too-close beam is kept as a blind one (docs/perception.md, Too-close
    # shadows): DLGP-CBF+ at-fault collisions 6 -> 3 of 325 worlds (2026-12-24).
    memory_too_close_shadows: true
    # Phantoms of too-close beams no held cell explains (docs/perception.md, Phantoms of
    # unexplained too-close beams): DLGP-CBF+ at-fault collisions 6 -> 1 in 850 runs, 5 more
    # time limits (2026-12-25).
    memory_too_close_phantoms: true
    memory_phantom_clearance: 0.1
    # No remembered cell under the robot (docs/perception.md, The robot's own cells): ends a
    # planner's stop on its own occupied cell, but clears a cylinder's cells the robot stands
    # within 0.07 m of (a creeping contact in crowds_0_069), so off (2026-12-25).
    memory_clear_footprint: false
    # Background segmentation (docs/perception.md): 0 turns it off.
    memory_background_age: 1.0
