# tf2_msgs/TFMessage only, for environments whose ROS 2 has no tf2_msgs (the PyPI wheels).
# The definition is identical to the upstream one, so the type hash is identical too and /tf
# interoperates with a real ROS 2 install. scripts/setup.sh builds it only where tf2_msgs is
# missing; on an apt install (the robot, Docker) the real package is used.
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME} "msg/TFMessage.msg" DEPENDENCIES geometry_msgs)
ament_export_dependencies(rosidl_default_runtime)
ament_package()
