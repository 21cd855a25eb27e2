perception_node:
  ros__parameters:
    gate_max_growth: 0.0
