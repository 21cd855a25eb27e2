perception_node:
  ros__parameters:
    axial_velocity_elongation: 3.0
    memory_clear_footprint: true
controller_node:
  ros__parameters:
    planner_route_tolerance: 0.1
