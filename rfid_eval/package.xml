<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rfid_eval</name>
  <version>0.1.0</version>
  <description>Headless evaluation of the RFID approach: evaluator, Monte Carlo benchmark, paper reproduction report, run records and plots.</description>
  <maintainer email="maintainers@rfid-approach.dev">RFID approach maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rfid_core</exec_depend>
  <exec_depend>rfid_localizer</exec_depend>
  <exec_depend>rfid_mpc_planner</exec_depend>
  <exec_depend>rfid_motion</exec_depend>
  <exec_depend>wmr_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- dask, distributed (rfid_eval.batch): batches of headless approaches (Monte Carlo runs,
       parameter sweeps) on a local pool of worker processes or on any Dask cluster -->
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <!-- rosbags (PyPI, requirements/runtime.txt; no rosdep key): reads and writes ROS 2 bags without a rosbag2 install -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
