controller_node:
  ros__parameters:
    planner_route_tolerance: 0.1
