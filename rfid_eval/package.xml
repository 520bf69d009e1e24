<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rfid_eval</name>
  <version>0.1.0</version>
  <description>Headless evaluation of the RFID approach: evaluator, Monte Carlo benchmark, paper reproduction report and plots. Not needed on a robot; its Dask comes from pip (requirements/eval.txt), not rosdep.</description>
  <maintainer email="maintainers@rfid-approach.dev">RFID approach maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rfid_core</exec_depend>
  <exec_depend>rfid_sim</exec_depend>
  <exec_depend>rfid_localizer</exec_depend>
  <exec_depend>rfid_mpc_planner</exec_depend>
  <exec_depend>rfid_motion</exec_depend>
  <exec_depend>wmr_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- dask, distributed (rfid_eval.batch): batches of headless approaches (Monte Carlo runs,
       parameter sweeps) on a local pool of worker processes or on any Dask cluster. The
       rosdistro has no rosdep key for either, so rosdep does not install them: they come from
       pip (pip install -r requirements/eval.txt; scripts/bootstrap.sh does). No package of the
       robot stack depends on rfid_eval. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>ament_index_python</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
