# Perception with hidden round movers followed by their silhouettes of too-close beams
# (docs/perception.md, Silhouettes), on top of the shipped configuration.
perception_node:
  ros__parameters:
    memory_blind_silhouettes: true
