perception_node:
  ros__parameters:
    axial_velocity_elongation: 3.0
