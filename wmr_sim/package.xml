<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wmr_sim</name>
  <version>0.1.0</version>
  <description>Simulated differential-drive base: takes cmd_vel, publishes odometry, ground truth, TF and /clock.</description>
  <maintainer email="maintainers@rfid-approach.dev">RFID approach maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rfid_core</exec_depend>
  <exec_depend>rfid_ros</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- on a ROS install its own; elsewhere the workspace's tf2_msgs (see scripts/bootstrap.sh) -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
