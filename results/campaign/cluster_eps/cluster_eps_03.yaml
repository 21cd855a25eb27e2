perception_node:
  ros__parameters:
    cluster_eps: 0.3
