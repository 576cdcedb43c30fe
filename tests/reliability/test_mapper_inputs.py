"""Reliability suite: malformed clouds and odometry into a real occupancy_mapper over DDS.

Every bad input must be rejected with its cause counted on /diagnostics, the node must stay
up, and a good cloud afterwards must still be mapped (and the map published stays bounded).
The decoding rules themselves are checked without ROS first.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from mntf_common.errors import MessageError
from mntf_mapping.core.occupancy import Extrinsics, OccupancyMapper, OccupancyOptions, Pose2D
from mntf_mapping.errors import MapTooLarge


def _cloud(points: np.ndarray, frame: str = "hesai_lidar", stamp: float = 0.0):  # type: ignore[no-untyped-def]
    """A PointCloud2 with x, y, z float32 and ring uint16 (point_step 14), one ring."""
    from sensor_msgs.msg import PointCloud2, PointField

    msg = PointCloud2()
    msg.header.frame_id = frame
    msg.header.stamp.sec = int(stamp)
    msg.header.stamp.nanosec = int(round((stamp - int(stamp)) * 1e9))
    msg.fields = [
        PointField(name="x", offset=0, datatype=PointField.FLOAT32, count=1),
        PointField(name="y", offset=4, datatype=PointField.FLOAT32, count=1),
        PointField(name="z", offset=8, datatype=PointField.FLOAT32, count=1),
        PointField(name="ring", offset=12, datatype=PointField.UINT16, count=1),
    ]
    rec = np.zeros(len(points), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("ring", "<u2")])
    rec["x"], rec["y"], rec["z"] = points[:, 0], points[:, 1], points[:, 2]
    msg.point_step = 14
    msg.width, msg.height = len(points), 1
    msg.row_step = 14 * len(points)
    msg.data = rec.tobytes()
    return msg


def _ring(radius: float = 3.0, n: int = 360) -> np.ndarray:
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.zeros(n)]).astype(np.float32)


def _bad_clouds() -> dict[str, object]:
    """defect -> a cloud with it."""
    out: dict[str, object] = {}
    m = _cloud(_ring())
    m.point_step = 10  # smaller than the fields' layout
    out["point_step"] = m
    m = _cloud(_ring())
    m.fields[3].offset = 40  # past point_step
    out["point_step_offset"] = m
    m = _cloud(_ring())
    m.fields[1].name = "x"  # duplicate names
    out["fields"] = m
    m = _cloud(_ring())
    m.data = m.data[:100]
    out["size"] = m
    m = _cloud(_ring())
    m.fields = [f for f in m.fields if f.name != "z"]
    out["fields_missing"] = m
    m = _cloud(_ring())
    m.fields[0].datatype = 99
    out["fields_type"] = m
    m = _cloud(_ring())
    m.fields[2].count = 1000
    out["point_step_count"] = m
    m = _cloud(_ring(), frame="elsewhere")
    out["frame"] = m
    return out


@pytest.mark.parametrize(
    ("defect", "cause"),
    [
        ("point_step", "point_step"),
        ("point_step_offset", "point_step"),
        ("point_step_count", "point_step"),
        ("fields", "fields"),
        ("fields_missing", "fields"),
        ("fields_type", "fields"),
        ("size", "size"),
    ],
)
def test_malformed_clouds_are_message_errors_naming_the_problem(defect: str, cause: str) -> None:
    from mntf_common.conversions import cloud_from_msg

    with pytest.raises(MessageError) as err:
        cloud_from_msg(_bad_clouds()[defect])  # type: ignore[arg-type]
    assert err.value.cause == cause


def test_far_returns_are_dropped_and_a_jump_cannot_grow_the_map() -> None:
    m = OccupancyMapper(OccupancyOptions())
    ext = Extrinsics(0.0, 0.0, 0.5, 0.0)
    pts = _ring(3.0)
    pts[0] = (100_000.0, 0.0, 0.0)  # 100 km
    m.integrate(pts, len(pts), Pose2D(0.0, 0.0, 0.0), ext)
    before = m.grid()
    assert before.cols * before.resolution < 40.0  # the far point did not grow the grid
    with pytest.raises(MapTooLarge, match="beyond max_size"):
        m.integrate(_ring(3.0), 360, Pose2D(1e5, 1e5, 0.0), ext)
    after = m.grid()
    assert after.data.shape == before.data.shape and np.array_equal(after.data, before.data)


@pytest.mark.ros
def test_the_mapper_survives_every_bad_input_and_counts_it(launch_stack, ros_node) -> None:  # type: ignore[no-untyped-def]
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import OccupancyGrid, Odometry
    from sensor_msgs.msg import PointCloud2
    from tf2_msgs.msg import TFMessage

    from mntf_common.conversions import grid_from_msg, transform_to_msg
    from mntf_common.core.transforms import Planar
    from mntf_common.qos import LATCHED, RELIABLE
    from mntf_common.tf import TF_STATIC_QOS

    launch = launch_stack(("occupancy_mapper",))
    # The LiDAR mount, as robot_state_publisher would latch it.
    static = ros_node.create_publisher(TFMessage, "/tf_static", TF_STATIC_QOS)
    mount = transform_to_msg("base_link", "hesai_lidar", ros_node.get_clock().now().to_msg(), Planar(0.25, 0.0, 0.55))
    static.publish(TFMessage(transforms=[mount]))
    odom_pub = ros_node.create_publisher(Odometry, "/odom", 10)
    cloud_pub = ros_node.create_publisher(PointCloud2, "/lidar_points", 10)
    maps: list = []
    diags: list = []
    ros_node.create_subscription(OccupancyGrid, "/map", maps.append, LATCHED)
    ros_node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, RELIABLE)

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(ros_node, timeout_sec=0.02)

    t = [100.0]

    def odom(x: float, y: float, dt: float = 0.02, stamp: float | None = None) -> None:
        msg = Odometry()
        t[0] = t[0] + dt if stamp is None else stamp
        msg.header.stamp.sec = int(t[0])
        msg.header.stamp.nanosec = int(round((t[0] - int(t[0])) * 1e9))
        msg.header.frame_id = "odom"
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation.w = 1.0
        odom_pub.publish(msg)
        spin(0.01)  # best-effort readers drop what comes faster than they read

    end = time.monotonic() + 20
    while (
        odom_pub.get_subscription_count() == 0 or cloud_pub.get_subscription_count() == 0
    ) and time.monotonic() < end:
        spin(0.1)
        launch.supervisor.check()
    spin(0.5)

    def good_cloud() -> None:
        for _ in range(3):
            odom(0.0, 0.0)
        cloud_pub.publish(_cloud(_ring(3.0), stamp=t[0] - 0.02))
        for _ in range(3):
            odom(0.0, 0.0)

    good_cloud()
    spin(1.5)
    assert maps, "no map after a good cloud"
    first = grid_from_msg(maps[-1])
    for cloud in _bad_clouds().values():
        odom(0.0, 0.0)
        cloud_pub.publish(cloud)
        spin(0.02)
        odom(0.0, 0.0)
    far = _ring(3.0)
    far[:10] = (100_000.0, 0.0, 0.0)
    odom(0.0, 0.0)
    cloud_pub.publish(_cloud(far, stamp=t[0]))
    odom(0.0, 0.0)
    odom(float("nan"), 0.0)
    odom(5000.0, 0.0, dt=0.0)  # a 5 km jump with an unchanged stamp
    odom(1e5, 1e5)  # and one to (1e5, 1e5), followed by clouds there
    for _ in range(3):
        odom(1e5, 1e5)
    cloud_pub.publish(_cloud(_ring(3.0), stamp=t[0] - 0.02))
    for _ in range(3):
        odom(1e5, 1e5)
    odom(0.0, 0.0, stamp=t[0] - 50.0)  # backwards
    spin(3.0)
    launch.supervisor.check()  # still running
    want = {"point_step", "fields", "size", "frame", "map_size", "odom_non_finite", "odom_jump", "odom_backwards"}
    got: dict[str, int] = {}
    end = time.monotonic() + 10
    while time.monotonic() < end:
        if diags:
            got = {
                kv.key.removeprefix("rejected_"): int(kv.value)
                for kv in diags[-1].status[0].values
                if kv.key.startswith("rejected_")
            }
            if want <= set(got):
                break
        spin(0.2)
    assert want <= set(got), f"rejections counted: {got}"
    assert got["point_step"] >= 3 and got["fields"] >= 3
    # Back home: a good cloud is mapped as before; the map never grew towards the jumps.
    t[0] += 100.0
    good_cloud()
    spin(1.5)
    launch.supervisor.check()
    last = grid_from_msg(maps[-1])
    assert last.cols * last.resolution < 100.0 and last.rows * last.resolution < 100.0
    assert last.data.shape == first.data.shape
