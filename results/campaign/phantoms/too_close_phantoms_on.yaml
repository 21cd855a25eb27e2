perception_node:
  ros__parameters:
    memory_too_close_phantoms: true
