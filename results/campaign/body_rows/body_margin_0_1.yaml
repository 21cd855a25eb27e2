# DLGP-CBF+ body rows with the leading point's margin (0.1 m) instead of 0: the first variant,
# measured on 29 worlds and not kept (docs/experiment_and_campaigns.md).
barrier_node:
  ros__parameters:
    body_rows: true
    body_margin: 0.1
