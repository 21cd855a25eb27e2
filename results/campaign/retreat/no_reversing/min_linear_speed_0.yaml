# DLGP-CBF+ without reversing (on top of the shipped retreat rule): the "without reversing" row of
# docs/experiment_and_campaigns.md, Retreat before approach. Not the default.
controller_node:
  ros__parameters:
    min_linear_speed: 0.0
