# DLGP-CBF barrier node (paper defaults; numerics documented in docs/barrier.md).
barrier_node:
  ros__parameters:
    barrier: dlgp_cbf
    length_scale: 0.9
    c_s: 1.0
    d_shift: 0.1
    # Safety parameter: the nugget and the downsampling move the h = 0 level set (docs/barrier.md).
    nugget: 1.0e-4
    weights: positive
    downsample_strategy: voxel_nearest
    voxel_size: 0.2
    max_points: 30
    # The paper's nearest points, by distance alone.
    approach_horizon: 0.0
    input_timeout: 0.5
    publish_field: false
