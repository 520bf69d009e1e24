<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rfid_core</name>
  <version>0.1.0</version>
  <description>ROS-free models shared by the RFID approach nodes (units, sensor model, kinematics), and small rclpy helpers in rfid_core.ros.</description>
  <maintainer email="maintainers@rfid-approach.dev">RFID approach maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- rfid_core.ros only: the nodes' shared parameter, diagnostics, QoS and entry-point helpers -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
