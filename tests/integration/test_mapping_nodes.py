"""Simulator -> occupancy_mapper -> room_segmenter over DDS, and the sample bag replayed into them."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_world
from drive import Driver

from mntf_common.core.world import labels_path_for, load_labels, load_world

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[2]


def agreement(mapped, world) -> tuple[float, int]:  # type: ignore[no-untyped-def]
    from mntf_mapping.core.evaluate import score_map

    sc = score_map(mapped, world)
    return sc.agreement, sc.observed


class Collector:
    def __init__(self, node) -> None:  # type: ignore[no-untyped-def]
        from nav_msgs.msg import OccupancyGrid

        from mntf_common.qos import LATCHED
        from mntf_msgs.msg import NavGraph, RoomArray, RoomLabels

        self.maps: list = []
        self.rooms: list = []
        self.labels: list = []
        self.graphs: list = []
        node.create_subscription(OccupancyGrid, "/map", self.maps.append, LATCHED)
        node.create_subscription(RoomArray, "/mntf/rooms", self.rooms.append, LATCHED)
        node.create_subscription(RoomLabels, "/mntf/room_labels", self.labels.append, LATCHED)
        node.create_subscription(NavGraph, "/mntf/nav_graph", self.graphs.append, LATCHED)


def confirmed_cells_never_change(labels_msgs, rooms_msgs) -> int:  # type: ignore[no-untyped-def]
    from mntf_mapping.conversions import labels_from_msg

    first_seen: dict[int, set] = {}
    checked = 0
    by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in rooms_msgs}
    for lm in labels_msgs:
        rooms = by_stamp.get((lm.header.stamp.sec, lm.header.stamp.nanosec))
        if rooms is None:
            continue
        lab = labels_from_msg(lm)
        res = lm.info.resolution
        off = (int(round(lm.info.origin.position.y / res)), int(round(lm.info.origin.position.x / res)))
        for room in rooms.rooms:
            rr, cc = np.nonzero(lab == room.id)
            cells = set(zip((rr + off[0]).tolist(), (cc + off[1]).tolist(), strict=True))
            if room.id in first_seen:
                assert cells == first_seen[room.id], f"confirmed room {room.id} changed"
                checked += 1
            elif room.confirmed:
                first_seen[room.id] = cells
    return checked


def test_live_mapping_and_rooms_on_a_shared_world(launch_stack, ros_node) -> None:  # type: ignore[no-untyped-def]
    import rclpy

    from mntf_common.conversions import grid_from_msg

    world_path = shared_world("ipa_Freiburg52_scan")
    world = load_world(world_path).grid
    sim = launch_stack(
        ("simulator", "occupancy_mapper", "room_segmenter"),
        world=str(world_path),
        overrides={"simulator": {"azimuth_step_deg": "0.72", "odom_origin_at_start": "false"}},
    )
    col = Collector(ros_node)
    driver = Driver(ros_node, world, sim.supervisor)
    driver.wait_pose()
    for goal in driver.far_goals(2, seed=3, min_dist=6.0):
        driver.go(goal)
    end = time.monotonic() + 5
    while time.monotonic() < end:
        rclpy.spin_once(ros_node, timeout_sec=0.05)
    assert col.maps and col.rooms
    mapped = grid_from_msg(col.maps[-1])
    score, observed = agreement(mapped, world)
    assert observed * mapped.resolution**2 > 40.0  # it saw a good part of the building
    assert score >= 0.98, f"map agrees with the world on {score:.4f} of observed cells"
    gt = load_labels(labels_path_for(world_path), world.data.shape)
    # Every confirmed room lies mostly in one ground-truth room.
    from mntf_mapping.conversions import labels_from_msg

    lab = labels_from_msg(col.labels[-1])
    r0 = int(round(col.labels[-1].info.origin.position.y / world.resolution))
    c0 = int(round(col.labels[-1].info.origin.position.x / world.resolution))
    for room in col.rooms[-1].rooms:
        if not room.confirmed or room.area < 2.0:
            continue
        rr, cc = np.nonzero(lab == room.id)
        wr, wc = rr + r0, cc + c0
        ok = (wr >= 0) & (wr < world.rows) & (wc >= 0) & (wc < world.cols)
        v, n = np.unique(gt[wr[ok], wc[ok]], return_counts=True)
        assert n[v > 0].max() / len(rr) > 0.85, f"room {room.id} spans several ground-truth rooms"
    confirmed_cells_never_change(col.labels, col.rooms)
    # RViz's markers are built only once someone subscribes: a late subscriber gets them.
    from visualization_msgs.msg import MarkerArray

    from mntf_common.qos import LATCHED

    markers: list = []
    ros_node.create_subscription(MarkerArray, "/mntf/room_markers", markers.append, LATCHED)
    end = time.monotonic() + 10
    while not markers and time.monotonic() < end:
        rclpy.spin_once(ros_node, timeout_sec=0.05)
    assert markers, "no room markers for a subscriber that came late"
    cubes = next(m for m in markers[-1].markers if m.ns == "rooms")
    assert 0 < len(cubes.points) <= 20_000
    sim.supervisor.check()


def test_sample_bag_replayed_into_mapping_gives_the_live_map(launch_stack, ros_node) -> None:  # type: ignore[no-untyped-def]
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import PointCloud2

    from mntf_common.conversions import cloud_from_msg, grid_from_msg, yaw_from_quaternion
    from mntf_mapping.core.deskew import column_times
    from mntf_mapping.core.occupancy import (
        Extrinsics,
        OccupancyMapper,
        OccupancyOptions,
        Pose2D,
        interpolate_pose,
        interpolate_poses,
    )
    from mntf_sim.core.bag import BagReader

    bag = ROOT / "bags" / "sample_default"
    if not (bag / "metadata.yaml").exists():
        pytest.skip("sample bag absent")
    # What the mapping node computes from these messages, done here with the same core.
    clouds, poses = [], []
    with BagReader(bag) as reader:
        for m in reader.messages(["/lidar_points", "/odom"]):
            if m.topic == "/odom":
                o = deserialize_message(m.data, Odometry)
                t = o.header.stamp.sec + 1e-9 * o.header.stamp.nanosec
                p = o.pose.pose
                poses.append((t, Pose2D(p.position.x, p.position.y, yaw_from_quaternion(p.orientation))))
            else:
                clouds.append(deserialize_message(m.data, PointCloud2))
    poses.sort(key=lambda tp: tp[0])
    offline = OccupancyMapper(OccupancyOptions())
    for c in clouds:
        pts = cloud_from_msg(c)
        t = c.header.stamp.sec + 1e-9 * c.header.stamp.nanosec
        times = column_times(pts["timestamp"], len(pts) // 16, t)  # deskewed, as the node does
        pose = interpolate_poses(poses, times) if times is not None else None
        pose = pose if pose is not None else interpolate_pose(poses, t)
        if pose is None:
            continue  # a sweep that began before the first odometry: the node skips it too
        xyz = np.column_stack([pts["x"], pts["y"], pts["z"]]).astype(np.float32)
        offline.integrate(xyz, len(pts) // 16, pose, Extrinsics())
    expected = offline.grid()

    stack = launch_stack(
        ("occupancy_mapper", "room_segmenter"),
        use_sim_time=True,
        overrides={"occupancy_mapper": {"publish_period": "0.2"}},
    )
    col = Collector(ros_node)
    play = launch_stack(
        ("player",),
        overrides={
            "player": {
                "bag": str(bag),
                "rate": "2.0",
                "wait_for_subscribers": "20.0",
                "topics": "['/lidar_points','/odom','/clock','/tf_static']",
            }
        },
    )
    end = time.monotonic() + 120
    while time.monotonic() < end and not play.supervisor.poll_dead():
        rclpy.spin_once(ros_node, timeout_sec=0.05)
    end = time.monotonic() + 4
    while time.monotonic() < end:
        rclpy.spin_once(ros_node, timeout_sec=0.05)
    stack.supervisor.check()
    got = grid_from_msg(col.maps[-1])
    assert (got.origin_x, got.origin_y) == pytest.approx((expected.origin_x, expected.origin_y))
    assert got.data.shape == expected.data.shape
    same = float(np.mean(got.data == expected.data))
    # Odometry and clouds arrive with sensor-data QoS (best effort, as from the real drivers):
    # an odometry sample dropped under load changes an interpolated pose by millimetres and
    # flips a few edge cells, so the match is near-exact rather than exact.
    assert same >= 0.999, f"replayed map matches the offline map on {same:.5f} of cells"
    # And it matches the world it was driven in (the bundled default world).
    from mntf_bringup import paths

    score, _ = agreement(got, load_world(paths.default_world()).grid)
    assert score >= 0.98
    assert col.rooms and col.graphs and col.graphs[-1].nodes
    confirmed_cells_never_change(col.labels, col.rooms)
