perception_node:
  ros__parameters:
    split_shared_clusters: true
    memory_silhouette_peak_speed: true
