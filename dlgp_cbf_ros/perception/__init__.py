"""Local perception (paper section III-A): obstacle grid, clusters, ellipses, tracks, velocities.

Pure modules without rclpy; :class:`~dlgp_cbf_ros.perception.pipeline.PerceptionPipeline` chains
them and the perception node only converts messages.
"""
