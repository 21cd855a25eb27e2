perception_node:
  ros__parameters:
    memory_unobserved_frontier: true
