# DLGP-CBF+ rows for movers (docs/barrier.md, Rows for movers), the values shipped in
# config/barrier_dlgp_cbf_plus.yaml since 2026-12-24: the "on" side of the stored campaigns.
barrier_node:
  ros__parameters:
    plus_split_speed: 0.05
    approach_horizon: 1.0
    plus_mover_headway: 1.0
