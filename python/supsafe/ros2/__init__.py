"""ROS 2 integration: the bridge between messages (their conversions live in
:mod:`supsafe.online.messages`) and the online trainer, and the node (``supsafe ros2 train|drive``;
rclpy is imported only when the node is made, so supsafe installs and imports without ROS)."""

__all__ = ["bridge", "node"]
