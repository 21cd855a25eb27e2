# Perception with the lanes of hidden movers (docs/perception.md, Hidden movers), on top of the
# shipped configuration.
perception_node:
  ros__parameters:
    memory_hidden_lanes: true
