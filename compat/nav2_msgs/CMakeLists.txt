# nav2_msgs/action/ComputePathToPose only, for environments whose ROS 2 has no nav2_msgs (the
# PyPI wheels). The definition is nav2_msgs 1.3.11's (Jazzy) unchanged, so the type hashes are
# the real package's and Nav2's behaviour trees and nav2_simple_commander can call the planner.
# scripts/setup.sh builds it only where nav2_msgs is missing; on an apt install (the robot,
# Docker) the real ros-jazzy-nav2-msgs is used.
cmake_minimum_required(VERSION 3.8)
project(nav2_msgs)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(action_msgs REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME} "action/ComputePathToPose.action"
  DEPENDENCIES builtin_interfaces geometry_msgs nav_msgs action_msgs)
ament_export_dependencies(rosidl_default_runtime)
ament_package()
