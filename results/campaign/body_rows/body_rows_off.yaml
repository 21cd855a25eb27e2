# DLGP-CBF+ without the body rows (the leading point rows alone, the configuration before them):
# the "without body rows" rows of docs/experiment_and_campaigns.md.
barrier_node:
  ros__parameters:
    body_rows: false
