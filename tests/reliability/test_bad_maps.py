"""Reliability suite: malformed maps and room messages into the segmenter, trainer and planner.

An OccupancyGrid whose data does not fill its header, of size 0 x 0, or with a rotated origin,
and RoomLabels / RoomArray / NavGraph that contradict the map: every node stays up, and a good
map afterwards is still planned on.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from conftest import generated_world

pytestmark = pytest.mark.ros


def test_bad_maps_and_rooms_stop_no_node(launch_stack, ros_node, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    import rclpy
    from nav_msgs.msg import OccupancyGrid
    from ros_helpers import call, pose_stamped, wait_for_service

    from mntf_common.conversions import grid_to_msg
    from mntf_common.core.world import load_world
    from mntf_common.qos import LATCHED
    from mntf_msgs.msg import NavGraph, RoomArray, RoomLabels
    from mntf_msgs.srv import PlanPath
    from mntf_planner.core.clearance import ClearanceMap

    world = generated_world(tmp_path, "w", rooms=3, seed=3)
    launch = launch_stack(("room_segmenter", "trainer", "planner"), out=str(tmp_path / "models"))
    grid = load_world(world).grid
    map_pub = ros_node.create_publisher(OccupancyGrid, "/map", LATCHED)
    labels_pub = ros_node.create_publisher(RoomLabels, "/mntf/room_labels", LATCHED)
    rooms_pub = ros_node.create_publisher(RoomArray, "/mntf/rooms", LATCHED)
    graph_pub = ros_node.create_publisher(NavGraph, "/mntf/nav_graph", LATCHED)

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(ros_node, timeout_sec=0.05)

    end = time.monotonic() + 30
    while map_pub.get_subscription_count() < 3 and time.monotonic() < end:
        spin(0.1)
    stamp = ros_node.get_clock().now().to_msg()
    short = grid_to_msg(grid, stamp)
    short.data = short.data[:100]
    empty = OccupancyGrid()
    rotated = grid_to_msg(grid, stamp)
    rotated.info.origin.orientation.z, rotated.info.origin.orientation.w = 0.7071, 0.7071
    huge = OccupancyGrid()
    huge.info.width, huge.info.height, huge.info.resolution = 100_000, 100_000, 0.05
    nan_res = grid_to_msg(grid, stamp)
    nan_res.info.resolution = float("nan")
    bad_labels = RoomLabels()
    bad_labels.info = grid_to_msg(grid, stamp).info
    bad_labels.data = [1, 2, 3]
    bad_rooms = RoomArray()
    bad_rooms.header.stamp = stamp
    graph = NavGraph()
    for msg in (short, empty, rotated, huge, nan_res):
        map_pub.publish(msg)
        spin(0.5)
    labels_pub.publish(bad_labels)
    rooms_pub.publish(bad_rooms)
    graph_pub.publish(graph)
    spin(3.0)
    launch.supervisor.check()
    # A good map afterwards is planned on.
    map_pub.publish(grid_to_msg(grid, ros_node.get_clock().now().to_msg()))
    cmap = ClearanceMap(grid, 0.30)
    import numpy as np

    cells = np.argwhere(cmap.fits(0.5))
    a = tuple(float(v) for v in grid.cell_to_world(*cells[0]))
    b = tuple(float(v) for v in grid.cell_to_world(*cells[-1]))
    client = ros_node.create_client(PlanPath, "/mntf/plan_path")
    wait_for_service(client, supervisor=launch.supervisor)
    end = time.monotonic() + 60
    while True:
        r = call(ros_node, client, PlanPath.Request(start=pose_stamped(*a), goal=pose_stamped(*b)))
        if r.error_code == PlanPath.Response.NONE or time.monotonic() > end:
            break
        spin(0.5)
    assert r.error_code == PlanPath.Response.NONE, (r.error_code, r.error_msg)
    launch.supervisor.check()
