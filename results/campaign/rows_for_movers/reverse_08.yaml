# DLGP-CBF+ reversing at the paper preset's top speed: measured, not kept (docs/experiment_and_campaigns.md,
# Retreat before approach, "Faster reversing").
controller_node:
  ros__parameters:
    min_linear_speed: -0.8
