<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rfid_motion</name>
  <version>0.1.0</version>
  <description>Motion executor: executes MotionCommand windows (turn in place, then drive straight) on any ROS 2 base through cmd_vel, closed loop on odometry, and reports what it did.</description>
  <maintainer email="maintainers@rfid-approach.dev">RFID approach maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rfid_interfaces</exec_depend>
  <exec_depend>rfid_core</exec_depend>
  <exec_depend>rfid_ros</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_index_python</test_depend>
  <test_depend>python3-yaml</test_depend>
  <!-- the core is tested driving the simulated base -->
  <test_depend>wmr_sim</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
