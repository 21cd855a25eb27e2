perception_node:
  ros__parameters:
    unpaired_cost: 0.5
