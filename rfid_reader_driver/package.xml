<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rfid_reader_driver</name>
  <version>0.1.0</version>
  <description>UHF RFID reader node: scan sequencing over transmit intensities and antenna angles, with a simulated and a serial (M100/QM100) backend.</description>
  <maintainer email="maintainers@rfid-approach.dev">RFID approach maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rfid_interfaces</exec_depend>
  <exec_depend>rfid_core</exec_depend>
  <!-- the simulated backend (backend: sim) and the serial emulator answer from its readers -->
  <exec_depend>rfid_sim</exec_depend>
  <exec_depend>rfid_ros</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-serial</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>diagnostic_msgs</test_depend>
  <test_depend>lifecycle_msgs</test_depend>
  <test_depend>builtin_interfaces</test_depend>
  <!-- llrpkit (test/llrp_rig.py): the LLRP reader emulator the LLRP backend is tested against.
       The rosdistro has no rosdep key for it: it comes from pip (pip install -r
       requirements/test.txt; scripts/bootstrap.sh does), and its tests skip without it. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
