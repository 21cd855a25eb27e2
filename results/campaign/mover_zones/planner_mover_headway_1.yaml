controller_node:
  ros__parameters:
    planner_mover_headway: 1.0
