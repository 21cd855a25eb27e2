# Perception whose hidden tracks take no background measurement (docs/perception.md, Hidden
# movers), on top of the shipped configuration.
perception_node:
  ros__parameters:
    memory_hidden_skip_background: true
