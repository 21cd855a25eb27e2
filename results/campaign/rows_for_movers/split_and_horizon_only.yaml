# DLGP-CBF+ rows for movers without the headway (measured with a first version of the horizon).
barrier_node:
  ros__parameters:
    plus_split_speed: 0.05
    approach_horizon: 1.0
