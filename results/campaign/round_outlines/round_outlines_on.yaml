# Perception with the round outlines of static circles remembered (docs/perception.md, Round
# outlines), on top of the shipped configuration.
perception_node:
  ros__parameters:
    memory_round_outlines: true
