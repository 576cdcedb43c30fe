<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mntf_bringup</name>
  <version>0.1.0</version>
  <description>The mntf command line, the process launcher, stack configuration and ros2 launch files for the robot.</description>
  <maintainer email="maintainers@mntf-project.org">mntf maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>mntf_client</exec_depend>
  <exec_depend>mntf_common</exec_depend>
  <exec_depend>mntf_sim</exec_depend>
  <exec_depend>mntf_mapping</exec_depend>
  <exec_depend>mntf_fields</exec_depend>
  <exec_depend>mntf_planner</exec_depend>
  <exec_depend>mntf_explorer</exec_depend>
  <exec_depend>mntf_eval</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>mntf_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
