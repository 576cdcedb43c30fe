# Run the stack on the B1 with host networking, so that it talks to the Hesai driver and the
# B1's ROS 2 driver on the same computer. Set ROS_DOMAIN_ID to the robot's domain.
services:
  mntf:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    network_mode: host
    ipc: host
    environment:
      - ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}
      # LOCALHOST keeps discovery on the robot itself; use SUBNET to reach a laptop running RViz.
      - ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
    volumes:
      - ${MNTF_MAPS:-./maps}:/maps
    command: >
      ros2 launch mntf_bringup mntf.launch.py nodes:=known_map world:=/maps/floor.yaml
