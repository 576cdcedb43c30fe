<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mntf_eval</name>
  <version>0.1.0</version>
  <description>Evaluation of mntf (paper Tables I and II): start-goal pairs, coverage of the reachable free area, planning success of a bundle and of one network for the whole map. Used by the CLI, benchmarks and tests; never on the robot.</description>
  <maintainer email="maintainers@mntf-project.org">mntf maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>mntf_common</exec_depend>
  <exec_depend>mntf_sim</exec_depend>
  <exec_depend>mntf_mapping</exec_depend>
  <exec_depend>mntf_fields</exec_depend>
  <exec_depend>mntf_planner</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <exec_depend>python3-ompl-pip</exec_depend>
  <exec_depend>python3-scikit-fmm-pip</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
