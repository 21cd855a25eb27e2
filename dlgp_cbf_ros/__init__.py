"""DLGP-CBF safe navigation for ROS 2 Jazzy: barrier, perception, control and simulator."""
