# mntf on the robot: an apt-installed ROS 2 Jazzy instead of the PyPI wheels used for
# development. Build from the repository root:  docker build -f docker/Dockerfile -t mntf .
FROM ros:jazzy-ros-base

ARG DEBIAN_FRONTEND=noninteractive
RUN apt-get update && apt-get install -y --no-install-recommends \
      python3-pip python3-venv python3-colcon-common-extensions \
      python3-numpy python3-scipy python3-opencv python3-yaml python3-sklearn python3-matplotlib \
      ros-jazzy-launch-ros ros-jazzy-rosbag2-storage-mcap ros-jazzy-tf2-msgs \
      ros-jazzy-nav-msgs ros-jazzy-sensor-msgs ros-jazzy-visualization-msgs ros-jazzy-nav2-msgs \
    && rm -rf /var/lib/apt/lists/*

# Python packages Debian lacks (or has too old), at the versions pinned in the repository.
# torch: on x86_64 pass the index of PyTorch's CPU wheels in TORCH_PIP_ARGS (the default
# index gives a multi-GB CUDA build); on the B1's Jetson use NVIDIA's wheel for its JetPack.
ARG TORCH_PIP_ARGS=""
COPY requirements.in constraints.txt /opt/mntf/
RUN pip3 install --break-system-packages --no-cache-dir ${TORCH_PIP_ARGS} \
      torch==2.13.0 safetensors==0.8.0 scikit-fmm==2025.6.23 rosbags==0.11.9 mcap==1.6.0 \
      mcap-ros2-support==0.6.0 tqdm==4.70.1 ompl==1.7.0

COPY mntf_msgs /opt/mntf/mntf_msgs
COPY mntf_client /opt/mntf/mntf_client
COPY mntf_common /opt/mntf/mntf_common
COPY mntf_sim /opt/mntf/mntf_sim
COPY mntf_mapping /opt/mntf/mntf_mapping
COPY mntf_fields /opt/mntf/mntf_fields
COPY mntf_planner /opt/mntf/mntf_planner
COPY mntf_explorer /opt/mntf/mntf_explorer
COPY mntf_eval /opt/mntf/mntf_eval
COPY mntf_bringup /opt/mntf/mntf_bringup
WORKDIR /opt/mntf/ros2_ws
RUN . /opt/ros/jazzy/setup.sh && colcon build --base-paths /opt/mntf --cmake-args -DBUILD_TESTING=OFF

COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "launch", "mntf_bringup", "mntf.launch.py", "nodes:=known_map"]
