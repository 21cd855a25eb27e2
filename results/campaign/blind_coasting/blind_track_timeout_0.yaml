# The obstacle memory without the blind-zone coasting of hidden movers (the code before it).
perception_node:
  ros__parameters:
    memory_blind_track_timeout: 0.0
