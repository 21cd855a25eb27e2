perception_node:
  ros__parameters:
    memory_hidden_needs_shadow: true
