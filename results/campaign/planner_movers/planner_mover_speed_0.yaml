controller_node:
  ros__parameters:
    planner_mover_speed: 0.0
