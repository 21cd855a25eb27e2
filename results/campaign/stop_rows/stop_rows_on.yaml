# DLGP-CBF+ with stop rows (docs/barrier.md, Stop rows), as the 325-world campaign ran it before it
# was shipped (the shipped configs now say the same): the barrier rows at the braking stop
# point replace the controller's first-order braking distance.
barrier_node:
  ros__parameters:
    stop_rows: true
controller_node:
  ros__parameters:
    braking_distance: false
