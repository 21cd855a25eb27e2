# DLGP-CBF+ as shipped before its stop rows (docs/experiment_and_campaigns.md, Stop rows,
# measured): the controller's first-order braking distance instead of the barrier's stop rows.
barrier_node:
  ros__parameters:
    stop_rows: false
controller_node:
  ros__parameters:
    braking_distance: true
