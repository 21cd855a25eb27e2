# DLGP-CBF+ with the one shared slack of the paper's QP (retreat before approach off): the
# "shared slack" row of docs/experiment_and_campaigns.md, Retreat before approach. Not the default.
controller_node:
  ros__parameters:
    retreat_weight: 0.0
