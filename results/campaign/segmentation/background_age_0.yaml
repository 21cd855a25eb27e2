perception_node:
  ros__parameters:
    memory_background_age: 0.0
