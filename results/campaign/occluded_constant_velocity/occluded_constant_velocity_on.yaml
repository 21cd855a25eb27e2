perception_node:
  ros__parameters:
    occluded_constant_velocity: true
