"""ros2 launch file for an apt-installed ROS 2 Jazzy (the robot, Docker).

Reads the same config/stack.yaml as ``mntf launch``, so both start the same nodes with the same
namespaces, remaps and per-node YAML. Example:

    ros2 launch mntf_bringup mntf.launch.py nodes:=known_map world:=/maps/floor.yaml

DDS confinement on the robot is the operator's choice (ROS_AUTOMATIC_DISCOVERY_RANGE in the
environment, e.g. in docker/compose.yaml); ``mntf launch`` sets LOCALHOST itself.
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

from mntf_bringup.core.stack import fill_template, load_stack, resolve_selection


def _nodes(context, *args, **kwargs):  # type: ignore[no-untyped-def]
    get = lambda name: context.launch_configurations.get(name, "")  # noqa: E731
    stack = load_stack(os.path.join(get_package_share_directory("mntf_bringup"), "config", "stack.yaml"))
    values = {k: get(k) for k in ("world", "bundle", "out", "use_sim_time")}
    namespace = get("namespace").strip("/")
    actions = []
    for node in resolve_selection(stack, get("nodes").split(",")):
        params = []
        cfg = os.path.join(get_package_share_directory(node.package), "config", f"{node.name}.yaml")
        if os.path.exists(cfg):
            params.append(cfg)
        # The user's file after the node's own (sections '/**/<node>:' reach any namespace).
        if get("params_file"):
            params.append(get("params_file"))
        overrides = {k: fill_template(t, values) for k, t in node.params}
        params.append({k: v for k, v in overrides.items() if v != ""})
        remaps = [
            (src, "/" + "/".join(p for p in (namespace, dst.strip("/")) if p) if dst.startswith("/") else dst)
            for src, dst in node.remaps
        ]
        ns = "/".join(p for p in (namespace, node.namespace) if p)
        actions.append(
            Node(
                package=node.package,
                executable=node.name,
                name=node.name,
                namespace=ns or None,
                parameters=params,
                remappings=remaps,
                output="screen",
            )
        )
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "nodes", default_value="known_map", description="comma-separated nodes or presets of stack.yaml"
            ),
            DeclareLaunchArgument("world", default_value="", description="map_server world YAML"),
            DeclareLaunchArgument("bundle", default_value="", description="map bundle directory"),
            DeclareLaunchArgument("out", default_value="", description="output directory"),
            DeclareLaunchArgument("use_sim_time", default_value="false", description="follow /clock"),
            DeclareLaunchArgument("namespace", default_value="", description="namespace pushed in front of every node"),
            DeclareLaunchArgument(
                "params_file", default_value="", description="parameter file for every node, after its own YAML"
            ),
            OpaqueFunction(function=_nodes),
        ]
    )
