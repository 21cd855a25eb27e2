perception_node:
  ros__parameters:
    split_round_parts: true
