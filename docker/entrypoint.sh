#!/bin/bash
set -e
source /opt/ros/jazzy/setup.bash
source /opt/mntf/ros2_ws/install/setup.bash
exec "$@"
