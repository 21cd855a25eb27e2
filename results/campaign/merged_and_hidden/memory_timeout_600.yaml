perception_node:
  ros__parameters:
    memory_timeout: 600.0
