<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>supsafe_ros</name>
  <version>0.2.0</version>
  <description>
    ROS 2 node of supsafe: online TD3 training of an F1Tenth car under a viability-kernel safety
    supervisor (the car never crashes and never stops to train), and supervised driving of a trained
    agent. The node's code is the supsafe Python package (pip install it into the ROS Python first);
    this package adds the executables `train` and `drive` and the launch file.
  </description>
  <maintainer email="supsafe@example.invalid">supsafe developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>ackermann_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
