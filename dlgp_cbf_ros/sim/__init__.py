"""Pure simulator core: worlds, robot kinematics, LiDAR models and the stepping simulator.

Nothing in this package imports rclpy; ``dlgp_cbf_ros.nodes.sim_node`` wraps it for ROS 2.
"""
