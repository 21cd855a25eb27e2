# DLGP-CBF+ without the rows for movers (the code before them): the "before" side of
# docs/experiment_and_campaigns.md, Rows for movers. Not the default.
barrier_node:
  ros__parameters:
    plus_split_speed: 0.0
    approach_horizon: 0.0
    plus_mover_headway: 0.0
