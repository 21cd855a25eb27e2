controller_node:
  ros__parameters:
    planner_own_cell_free: true
