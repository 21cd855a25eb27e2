barrier_node:
  ros__parameters:
    receding_credit: true
