<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rfid_core</name>
  <version>0.1.0</version>
  <description>ROS-free models shared by the RFID approach: units (the one place paper units meet REP 103), sensor models, kinematics, and ROS 2 bag I/O.</description>
  <maintainer email="maintainers@rfid-approach.dev">RFID approach maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- rosbags (PyPI, requirements/runtime.txt; no rosdep key): reads and writes ROS 2 bags without a rosbag2 install -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
