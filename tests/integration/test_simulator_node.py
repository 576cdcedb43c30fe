"""The simulator as a real node process on a shared world: clouds, odometry, cmd_vel, walls."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from conftest import building
from ros_helpers import wait_for_message

from mntf_common.conversions import yaw_from_quaternion
from mntf_common.core.world import load_world
from mntf_sim.core.heights import load_heights

pytestmark = pytest.mark.ros


def test_simulator_clouds_and_odometry(launch_stack, ros_node) -> None:  # type: ignore[no-untyped-def]
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import PointCloud2
    from tf2_msgs.msg import TFMessage

    from mntf_common.conversions import cloud_from_msg
    from mntf_common.qos import LATCHED, RELIABLE, SENSOR
    from mntf_msgs.msg import SimStatus

    world = building("office")
    launch = launch_stack(("simulator",), world=str(world), overrides={"simulator": {"azimuth_step_deg": "0.72"}})
    sup = launch.supervisor
    cloud_msg = wait_for_message(ros_node, PointCloud2, "/lidar_points", SENSOR, timeout=30, supervisor=sup)
    assert cloud_msg.header.frame_id == "hesai_lidar"
    assert cloud_msg.point_step == 26 and cloud_msg.height == 1 and not cloud_msg.is_dense
    assert [(f.name, f.offset, f.datatype) for f in cloud_msg.fields] == [
        ("x", 0, 7),
        ("y", 4, 7),
        ("z", 8, 7),
        ("intensity", 12, 7),
        ("ring", 16, 4),
        ("timestamp", 18, 8),
    ]
    assert cloud_msg.width == 16 * 500
    pts = cloud_from_msg(cloud_msg)
    assert sorted(np.unique(pts["ring"]).tolist()) == list(range(16))
    static = wait_for_message(ros_node, TFMessage, "/tf_static", LATCHED, supervisor=sup)
    assert static.transforms[0].child_frame_id == "hesai_lidar"
    lidar_x = static.transforms[0].transform.translation.x

    # Drive forward and turn; odometry follows, the cloud stays consistent with the world.
    pub = ros_node.create_publisher(Twist, "/cmd_vel", RELIABLE)
    odom0 = wait_for_message(ros_node, Odometry, "/odom", RELIABLE, supervisor=sup)
    cmd = Twist()
    cmd.linear.x = 0.4
    cmd.angular.z = 0.3
    end = time.monotonic() + 2.5
    while time.monotonic() < end:
        pub.publish(cmd)
        rclpy.spin_once(ros_node, timeout_sec=0.05)
    odom1 = wait_for_message(ros_node, Odometry, "/odom", RELIABLE, supervisor=sup)
    assert odom1.header.frame_id == "odom" and odom1.child_frame_id == "base_link"
    moved = math.hypot(
        odom1.pose.pose.position.x - odom0.pose.pose.position.x, odom1.pose.pose.position.y - odom0.pose.pose.position.y
    )
    assert 0.3 < moved < 1.5
    assert yaw_from_quaternion(odom1.pose.pose.orientation) > 0.2

    # A cloud and the ground truth at (nearly) the same time: no return lies behind a wall.
    got: dict[str, object] = {}
    subs = [
        ros_node.create_subscription(PointCloud2, "/lidar_points", lambda m: got.setdefault("cloud", m), SENSOR),
        ros_node.create_subscription(SimStatus, "/sim/status", lambda m: got.setdefault("status", m), RELIABLE),
    ]
    deadline = time.monotonic() + 20
    while len(got) < 2 and time.monotonic() < deadline:
        rclpy.spin_once(ros_node, timeout_sec=0.1)
    for s in subs:
        ros_node.destroy_subscription(s)
    status = got["status"]
    assert status.collision_count == 0
    pose = status.ground_truth
    yaw = yaw_from_quaternion(pose.orientation)
    grid = load_world(world).grid
    solid = load_heights(grid, world, 2.5) > 0
    pts = cloud_from_msg(got["cloud"])
    ok = np.isfinite(pts["x"])
    p = pts[ok]
    sx = pose.position.x + math.cos(yaw) * lidar_x
    sy = pose.position.y + math.sin(yaw) * lidar_x
    ang = np.arctan2(p["y"], p["x"]).astype(float) + yaw
    d = np.hypot(p["x"], p["y"]).astype(float)
    ts = np.linspace(0, 1, 200)[None, :] * np.maximum(d - 0.1, 0)[:, None]  # the robot moves a little between messages
    rr, cc = grid.world_to_cell(sx + ts * np.cos(ang)[:, None], sy + ts * np.sin(ang)[:, None])
    assert solid[rr, cc].mean() < 0.002
    sup.check()


def test_collision_stops_and_counts(launch_stack, ros_node) -> None:  # type: ignore[no-untyped-def]
    import rclpy
    from geometry_msgs.msg import Twist

    from mntf_common.qos import RELIABLE
    from mntf_msgs.msg import SimStatus

    world = building("house")
    launch = launch_stack(
        ("simulator",),
        world=str(world),
        overrides={"simulator": {"azimuth_step_deg": "3.0", "real_time_factor": "4.0", "publish_clock": "true"}},
    )
    pub = ros_node.create_publisher(Twist, "/cmd_vel", RELIABLE)
    cmd = Twist()
    cmd.linear.x = 1.0  # straight ahead until a wall
    last: list[SimStatus] = []
    sub = ros_node.create_subscription(SimStatus, "/sim/status", last.append, RELIABLE)
    end = time.monotonic() + 20
    while time.monotonic() < end and not (last and last[-1].collision_count > 0):
        pub.publish(cmd)
        rclpy.spin_once(ros_node, timeout_sec=0.05)
        launch.supervisor.check()
    ros_node.destroy_subscription(sub)
    assert last and last[-1].collision_count > 0
    truth = last[-1].ground_truth.position
    grid = load_world(world).grid
    from mntf_planner.core.clearance import ClearanceMap

    cm = ClearanceMap(grid, 0.0)
    assert cm.clearance_at(np.array([[truth.x, truth.y]]))[0] >= 0.30 - 1e-6
    assert last[-1].real_time_factor > 1.5  # faster than real time with /clock
