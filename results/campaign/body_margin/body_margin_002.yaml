# DLGP-CBF+ body rows keeping the footprint 0.02 m (the Kalman filter's position_noise) off the
# cells instead of 0; measured 2026-12-24, not kept (docs/perception.md, Cut runs).
barrier_node:
  ros__parameters:
    body_margin: 0.02
