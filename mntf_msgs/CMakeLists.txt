cmake_minimum_required(VERSION 3.8)
project(mntf_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(nav_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Room.msg"
  "msg/RoomArray.msg"
  "msg/GraphNode.msg"
  "msg/GraphEdge.msg"
  "msg/NavGraph.msg"
  "msg/EdgeWeights.msg"
  "msg/SubnetworkStatus.msg"
  "msg/SubnetworkStatusArray.msg"
  "msg/ExplorationStatus.msg"
  "msg/SimStatus.msg"
  "msg/RoomLabels.msg"
  "srv/PlanPath.srv"
  "srv/SaveMap.srv"
  "srv/LoadMap.srv"
  "srv/GetWeights.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs nav_msgs
)

# Where the workspace was built against the PyPI wheels, sourcing it also activates that venv.
set(MNTF_VENV "" CACHE PATH "virtual environment put first on PATH when the workspace is sourced")
ament_environment_hooks("${CMAKE_CURRENT_SOURCE_DIR}/env_hooks/mntf_venv.sh.in")

ament_export_dependencies(rosidl_default_runtime)
ament_package()
