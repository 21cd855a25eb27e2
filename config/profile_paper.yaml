# The paper's experiment as published (Table I): perception without the obstacle memory, without
# the window test of slow movers, with cell centres on obstacle_cells (the paper's M_o), without
# splitting clusters between tracks, without the growth gate and without the axial rule for
# wall pieces, all six added after the published results. Apply
# it last (after config/perception.yaml), e.g. launch_all --params config/profile_paper.yaml.
# The paper world sets range_min 0.1 m in its sensor section, so the memoryless grid is not
# blinded there.
perception_node:
  ros__parameters:
    memory: false
    velocity_window: 0.0
    cell_points: centre
    split_shared_clusters: false
    gate_max_growth: 0.0
    axial_velocity_elongation: 0.0
