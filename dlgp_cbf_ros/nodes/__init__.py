"""Thin rclpy nodes: each declares parameters, converts messages and calls a pure core module."""
