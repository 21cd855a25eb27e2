perception_node:
  ros__parameters:
    split_shared_clusters: true
