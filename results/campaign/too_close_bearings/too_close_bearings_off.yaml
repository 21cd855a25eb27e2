# Perception without too-close bearings (the code before 2026-12-24, evening; docs/perception.md,
# Too-close bearings), on top of the shipped configuration.
perception_node:
  ros__parameters:
    memory_too_close_bearings: false
