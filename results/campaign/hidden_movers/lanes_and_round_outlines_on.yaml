# Perception with both the lanes of hidden movers and the round outlines of static circles
# (docs/perception.md, Hidden movers and Round outlines), on top of the shipped configuration.
perception_node:
  ros__parameters:
    memory_hidden_lanes: true
    memory_round_outlines: true
