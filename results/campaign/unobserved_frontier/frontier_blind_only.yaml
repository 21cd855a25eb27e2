perception_node:
  ros__parameters:
    memory_unobserved_frontier: true
    memory_frontier_blind_only: true
