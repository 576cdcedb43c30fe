<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mntf_client</name>
  <version>0.1.0</version>
  <description>Calling the mntf planner from your own node: PlanClient (resend, deep response queue) and the service QoS. Depends on rclpy and mntf_msgs only.</description>
  <maintainer email="maintainers@mntf-project.org">mntf maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>mntf_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
