perception_node:
  ros__parameters:
    gate_max_growth: 0.25
    gate_round_tracks_only: true
