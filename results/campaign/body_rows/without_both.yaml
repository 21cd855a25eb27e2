# DLGP-CBF+ as before hidden movers and body rows (memory_blind_track_timeout 0, body_rows
# false): the "before" row of docs/experiment_and_campaigns.md, Movers hidden in the blind zone
# and body rows, and the configuration of every campaign before it.
perception_node:
  ros__parameters:
    memory_blind_track_timeout: 0.0
barrier_node:
  ros__parameters:
    body_rows: false
