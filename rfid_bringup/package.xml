<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rfid_bringup</name>
  <version>0.1.0</version>
  <description>Bringup of the RFID approach: the system table, the bringup runner, launch files, the approach monitor and the bag recorder.</description>
  <maintainer email="maintainers@rfid-approach.dev">RFID approach maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rfid_interfaces</exec_depend>
  <exec_depend>rfid_core</exec_depend>
  <exec_depend>rfid_ros</exec_depend>
  <exec_depend>rfid_localizer</exec_depend>
  <exec_depend>rfid_mpc_planner</exec_depend>
  <exec_depend>rfid_reader_driver</exec_depend>
  <exec_depend>rfid_motion</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
