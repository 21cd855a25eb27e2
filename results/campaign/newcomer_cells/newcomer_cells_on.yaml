perception_node:
  ros__parameters:
    memory_newcomer_cells: true
