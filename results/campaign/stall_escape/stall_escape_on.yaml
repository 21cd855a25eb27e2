# The controller's stall escape on top of a configuration without it (docs/controller.md,
# Stall escape): the campaign runs of docs/experiment_and_campaigns.md, "Stall escape".
controller_node:
  ros__parameters:
    stall_escape: true
