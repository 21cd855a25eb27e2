# Perception without the silhouettes of hidden movers (the code before 2026-12-24; docs/perception.md,
# Silhouettes), on top of the shipped configuration.
perception_node:
  ros__parameters:
    memory_blind_silhouettes: false
