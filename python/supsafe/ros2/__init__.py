"""ROS 2 integration: message conversions (plain functions, no ROS needed), the bridge between
messages and the online trainer, and the node (``supsafe ros2 train|drive``; rclpy is imported only
when the node is made, so supsafe installs and imports without ROS)."""

__all__ = ["conversions", "bridge", "node"]
