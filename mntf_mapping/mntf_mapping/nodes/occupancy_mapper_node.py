"""occupancy_mapper: PandarXT-16 clouds + odometry -> nav_msgs/OccupancyGrid on ``map``.

Wiring only (the algorithm is mntf_mapping.core.occupancy): each cloud is decoded, checked,
paired with the odometry pose at its stamp (interpolated) and integrated; the map is published
latched (reliable, transient local, depth 1) every ``publish_period`` in which it changed (a
robot standing still keeps integrating sweeps, but the same map again would cost every
subscriber a 1-2 MB message to decode: after exploring ipa_office_d that took the trainer's
CPU). The map frame is the
odometry frame at start-up (``map -> odom`` is the identity). Bad input (NaN/inf points, wrong
or missing fields, empty clouds, another frame, odometry that jumps or runs backwards) is
logged (throttled) and skipped; nothing already mapped is lost.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import rclpy
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import PointCloud2

from mntf_common.conversions import cloud_from_msg, grid_to_msg, yaw_from_quaternion
from mntf_common.errors import MessageError
from mntf_common.params import declare_config, param
from mntf_common.qos import LATCHED, SENSOR
from mntf_common.spinning import spin
from mntf_mapping.core.occupancy import Extrinsics, OccupancyMapper, OccupancyOptions, Pose2D, interpolate_pose


@dataclass(frozen=True)
class OccupancyMapperConfig:
    resolution: float = param(0.05, "Map cell size [m]", lo=0.01, hi=1.0)
    z_min: float = param(0.10, "Lowest obstacle height above the floor [m]", lo=0.0, hi=5.0)
    z_max: float = param(1.80, "Highest obstacle height above the floor [m]", lo=0.0, hi=10.0)
    p_hit: float = param(0.7, "Occupancy probability of a hit [1]", lo=0.5, hi=0.99)
    p_miss: float = param(0.4, "Occupancy probability of a miss [1]", lo=0.01, hi=0.5)
    p_min: float = param(0.12, "Lower clamp of the occupancy probability [1]", lo=0.001, hi=0.5)
    p_max: float = param(0.97, "Upper clamp of the occupancy probability [1]", lo=0.5, hi=0.999)
    max_free_range: float = param(15.0, "No-returns clear space up to this range [m]", lo=0.5, hi=120.0)
    min_range: float = param(0.3, "Ignore returns closer than this (the robot itself) [m]", lo=0.0, hi=5.0)
    lidar_x: float = param(0.25, "LiDAR position in base_link [m]", lo=-5.0, hi=5.0)
    lidar_y: float = param(0.0, "LiDAR position in base_link [m]", lo=-5.0, hi=5.0)
    lidar_z: float = param(0.55, "LiDAR height above the floor [m]", lo=0.0, hi=5.0)
    lidar_yaw: float = param(0.0, "LiDAR yaw in base_link [rad]", lo=-math.pi, hi=math.pi)
    lidar_frame: str = param("hesai_lidar", "Frame id clouds must carry (empty: any)")
    map_frame: str = param("map", "Frame of the published map")
    publish_period: float = param(0.5, "Publish the map at most this often [s]", lo=0.05, hi=60.0)
    max_odom_gap: float = param(
        0.5, "Largest odometry gap a cloud's pose may be interpolated across [s]", lo=0.01, hi=5.0
    )
    max_odom_speed: float = param(
        5.0, "Odometry faster than this is a jump: the pose history restarts [m/s]", lo=0.1, hi=100.0
    )


NODE_CONFIG = OccupancyMapperConfig


class OccupancyMapperNode(Node):
    def __init__(self) -> None:
        super().__init__("occupancy_mapper")
        self.config = c = declare_config(self, OccupancyMapperConfig)
        self.mapper = OccupancyMapper(
            OccupancyOptions(
                resolution=c.resolution,
                z_min=c.z_min,
                z_max=c.z_max,
                p_hit=c.p_hit,
                p_miss=c.p_miss,
                p_min=c.p_min,
                p_max=c.p_max,
                max_free_range=c.max_free_range,
                min_range=c.min_range,
            )
        )
        self.extrinsics = Extrinsics(c.lidar_x, c.lidar_y, c.lidar_z, c.lidar_yaw)
        self._poses: deque[tuple[float, Pose2D]] = deque(maxlen=2000)
        # Clouds wait here until odometry covers their stamp (like a tf message filter), so
        # that a pose is interpolated, never extrapolated, whatever order DDS delivers in.
        self._pending: deque[PointCloud2] = deque(maxlen=20)
        self._pub = self.create_publisher(OccupancyGrid, "map", LATCHED)
        self.create_subscription(Odometry, "odom", self._on_odom, SENSOR)
        self.create_subscription(PointCloud2, "lidar_points", self._on_cloud, SENSOR)
        self._dirty = False
        self._last: tuple[float, float, bytes] | None = None  # origin and cells last published
        self.integrated = 0
        self.create_timer(c.publish_period, self._publish)
        self.get_logger().info("mapping: waiting for lidar_points and odom")

    def _skip(self, why: str) -> None:
        self.get_logger().warn(f"cloud skipped: {why}", throttle_duration_sec=5.0)

    def _on_odom(self, msg: Odometry) -> None:
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        p = msg.pose.pose
        pose = Pose2D(p.position.x, p.position.y, yaw_from_quaternion(p.orientation))
        if not all(math.isfinite(v) for v in (t, pose.x, pose.y, pose.yaw)):
            self.get_logger().warn("odometry with non-finite values skipped", throttle_duration_sec=5.0)
            return
        if self._poses:
            t_last, last = self._poses[-1]
            if t < t_last:
                self.get_logger().warn(
                    f"odometry went back in time ({t_last:.3f} -> {t:.3f} s): history restarted",
                    throttle_duration_sec=5.0,
                )
                self._poses.clear()
            elif (
                t > t_last and math.hypot(pose.x - last.x, pose.y - last.y) / (t - t_last) > self.config.max_odom_speed
            ):
                self.get_logger().warn("odometry jumped: history restarted", throttle_duration_sec=5.0)
                self._poses.clear()
        self._poses.append((t, pose))
        self._drain()

    def _on_cloud(self, msg: PointCloud2) -> None:
        self._pending.append(msg)
        self._drain()

    def _drain(self) -> None:
        latest = self._poses[-1][0] if self._poses else -math.inf
        while self._pending:
            msg = self._pending[0]
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            if t > latest and t - latest < self.config.max_odom_gap and len(self._pending) < self._pending.maxlen:
                return  # odometry for this stamp is still on its way
            self._pending.popleft()
            self._integrate(msg)

    def _integrate(self, msg: PointCloud2) -> None:
        c = self.config
        if c.lidar_frame and msg.header.frame_id != c.lidar_frame:
            self._skip(f"frame '{msg.header.frame_id}' is not the LiDAR's '{c.lidar_frame}'")
            return
        try:
            pts = cloud_from_msg(msg)
        except MessageError as exc:
            self._skip(str(exc))
            return
        if len(pts) == 0:
            self._skip("no points")
            return
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        pose = interpolate_pose(list(self._poses), t, c.max_odom_gap)
        if pose is None:
            self._skip(f"no odometry at the cloud's stamp {t:.3f} s")
            return
        xyz = np.column_stack([pts["x"], pts["y"], pts["z"]]).astype(np.float32)
        xyz[~np.all(np.isfinite(xyz), axis=1)] = np.nan  # inf is no better than a no-return
        rings = len(np.unique(pts["ring"])) if "ring" in (pts.dtype.names or ()) else 1
        columns = len(pts) // rings if rings and len(pts) % rings == 0 else len(pts)
        try:
            self.mapper.integrate(xyz, columns, pose, self.extrinsics)
        except ValueError as exc:
            self._skip(str(exc))
            return
        self._dirty = True
        self.integrated += 1

    def _publish(self) -> None:
        if not self._dirty:
            return
        self._dirty = False
        grid = self.mapper.grid()
        key = (grid.origin_x, grid.origin_y, grid.data.shape[1].to_bytes(4, "little") + grid.data.tobytes())
        if key == self._last:
            return
        self._last = key
        self._pub.publish(grid_to_msg(grid, self.get_clock().now().to_msg(), self.config.map_frame))


def main(args: list[str] | None = None) -> None:
    # SIGINT raises KeyboardInterrupt here instead of shutting the context down under the
    # executor (which rclpy reports as an RCLError during a clean stop).
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = OccupancyMapperNode()
    try:
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
