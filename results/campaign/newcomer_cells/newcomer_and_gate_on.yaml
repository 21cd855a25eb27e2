perception_node:
  ros__parameters:
    memory_newcomer_cells: true
    gate_max_growth: 0.25
