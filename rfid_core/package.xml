<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rfid_core</name>
  <version>0.1.0</version>
  <description>ROS-free models shared by the RFID approach: units (the one place paper units meet REP 103), sensor models, kinematics, ROS 2 bag I/O, and the record of an approach (run_data, run_record) that the robot and the evaluation share.</description>
  <maintainer email="maintainers@rfid-approach.dev">RFID approach maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- rosbags: reads and writes ROS 2 bags (a run's recording, calibration data) without a
       rosbag2 install; the rosdep key installs it with pip -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- matplotlib: a run's trajectory plot (run_record.plot_run) -->
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- scipy: the guided calibration's maximum-likelihood fit (guided_calibration) -->
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
