perception_node:
  ros__parameters:
    memory_silhouette_renews: true
