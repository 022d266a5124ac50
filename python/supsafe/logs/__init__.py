"""Logs that ROS 2 tools open: a run recorded as a rosbag2 bag (MCAP storage, ROS 2 message schemas
— :mod:`~supsafe.logs.sim_recorder`, :mod:`~supsafe.logs.mcap_step_log`,
:mod:`~supsafe.logs.online_recorder`), and the offline check of a recorded drive against the
kernel (:mod:`~supsafe.logs.bag_check`). The bag libraries (``mcap``, ``mcap-ros2-support``,
``rosbags``) are the optional ``mcap`` extra. The format is docs/logs.md's."""
