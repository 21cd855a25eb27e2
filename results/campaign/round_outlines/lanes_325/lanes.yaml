perception_node:
  ros__parameters:
    memory_hidden_lanes: true
