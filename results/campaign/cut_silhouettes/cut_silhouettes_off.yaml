# Perception without cut silhouettes (the code before 2026-12-24, evening; docs/perception.md,
# Silhouettes, "Cut runs"), on top of the shipped configuration.
perception_node:
  ros__parameters:
    memory_cut_silhouettes: false
