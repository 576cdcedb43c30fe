"""occupancy_mapper: PandarXT-16 clouds + odometry -> nav_msgs/OccupancyGrid on ``map``.

Wiring only (the algorithm is mntf_mapping.core.occupancy): each cloud is decoded, checked,
paired with the odometry pose at its stamp (interpolated) and integrated; the map is published
latched (reliable, transient local, depth 1) every ``publish_period`` in which it changed (a
robot standing still keeps integrating sweeps, but the same map again would cost every
subscriber a 1-2 MB message to decode). The map frame is the odometry frame at start-up
(``map -> odom`` is the identity, which the node publishes on ``/tf`` at 20 Hz; with
``publish_map_to_odom`` false a localization node's ``map -> odom`` places each cloud instead).
The LiDAR mount comes from tf (``base_link -> hesai_lidar``, which robot_state_publisher or the
driver publishes on ``/tf_static``); a cloud is skipped, counted under ``tf``, while it is missing.

Points with NaN or infinite coordinates are no-returns (the Hesai driver marks a beam without
echo with NaN): they clear space as the core describes, they are not obstacles. Bad input is
skipped with a log line naming the problem, throttled per cause, and counted on
``/diagnostics``: clouds with missing, duplicate or overlapping fields, a ``point_step`` that
does not hold them, data shorter than the header says, no points, another frame, no odometry
at their stamp, or a sweep that would grow the map beyond ``max_map_size``; odometry with
non-finite values, that runs backwards, or that jumps (faster than ``max_odom_speed``, or
farther than ``max_odom_jump`` beyond that whatever the stamps) restarts the pose history.
Any other failure in a callback is caught at its edge, logged and counted: no message stops
the node, and nothing already mapped is lost.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import PointCloud2
from tf2_msgs.msg import TFMessage

from mntf_common.conversions import cloud_from_msg, grid_to_msg, transform_to_msg, yaw_from_quaternion
from mntf_common.core.health import Health, Level, RateMeter, stream_health, summary
from mntf_common.core.rejections import Rejections
from mntf_common.core.transforms import Planar
from mntf_common.diagnostics import Diagnostics
from mntf_common.errors import MessageError, TransformError
from mntf_common.lifecycle import ManagedNode
from mntf_common.params import declare_config, param, watch_config
from mntf_common.qos import LATCHED, SENSOR
from mntf_common.spinning import run_node
from mntf_common.tf import TF_QOS, TfListener
from mntf_mapping.core.deskew import column_times
from mntf_mapping.core.occupancy import (
    ColumnPoses,
    Extrinsics,
    OccupancyMapper,
    OccupancyOptions,
    Pose2D,
    interpolate_pose,
    interpolate_poses,
)
from mntf_mapping.errors import MapTooLarge

PENDING_CLOUDS = 20  # clouds held back at most while odometry catches up
# /diagnostics thresholds (docs/diagnostics.md): the PandarXT-16 sweeps at 10 Hz, odometry
# at 50 Hz (the B1 and the simulator).
MIN_CLOUD_RATE = 5.0  # [1/s] WARN below
CLOUD_SILENCE = 3.0  # [s] ERROR when clouds stopped this long
MIN_ODOM_RATE = 10.0  # [1/s] WARN below
ODOM_SILENCE = 1.0  # [s] ERROR when odometry stopped this long
MAP_TO_ODOM_PERIOD = 0.05  # [s] tf consumers look a transform up within tens of milliseconds


@dataclass(frozen=True)
class _Cloud:
    """A decoded sweep waiting for the odometry that covers it."""

    frame: str
    pts: npt.NDArray[np.void]
    columns: int
    stamp: float  # [s] header stamp
    times: npt.NDArray[np.float64] | None  # [s] each column's firing time (deskewing)


@dataclass(frozen=True)
class OccupancyMapperConfig:
    resolution: float = param(0.05, "Map cell size [m]", lo=0.01, hi=1.0)
    z_min: float = param(0.10, "Lowest obstacle height above the floor [m]", lo=0.0, hi=5.0, dynamic=True)
    z_max: float = param(1.80, "Highest obstacle height above the floor [m]", lo=0.0, hi=10.0, dynamic=True)
    p_hit: float = param(0.7, "Occupancy probability of a hit [1]", lo=0.5, hi=0.99, dynamic=True)
    p_miss: float = param(0.4, "Occupancy probability of a miss [1]", lo=0.01, hi=0.5, dynamic=True)
    p_min: float = param(0.12, "Lower clamp of the occupancy probability [1]", lo=0.001, hi=0.5, dynamic=True)
    p_max: float = param(0.97, "Upper clamp of the occupancy probability [1]", lo=0.5, hi=0.999, dynamic=True)
    max_free_range: float = param(15.0, "No-returns clear space up to this range [m]", lo=0.5, hi=120.0, dynamic=True)
    min_range: float = param(
        0.3, "Ignore returns closer than this (the robot itself) [m]", lo=0.0, hi=5.0, dynamic=True
    )
    lidar_frame: str = param("hesai_lidar", "Frame id clouds must carry (empty: any)")
    map_frame: str = param("map", "Frame of the published map")
    odom_frame: str = param("odom", "Frame of the odometry (REP 105)")
    base_frame: str = param("base_link", "Robot body frame, on the floor (the LiDAR mount is looked up from it)")
    publish_map_to_odom: bool = param(
        True,
        "Publish map -> odom (identity: the map is built in the odometry frame); false when a localization "
        "node (AMCL, slam_toolbox) publishes it, whose map -> odom then places every cloud",
    )
    publish_period: float = param(0.5, "Publish the map at most this often [s]", lo=0.05, hi=60.0)
    max_odom_gap: float = param(
        0.5, "Largest odometry gap a cloud's pose may be interpolated across [s]", lo=0.01, hi=5.0, dynamic=True
    )
    max_odom_speed: float = param(
        5.0, "Odometry faster than this is a jump: the pose history restarts [m/s]", lo=0.1, hi=100.0, dynamic=True
    )
    max_odom_jump: float = param(
        0.5,
        "Odometry moving farther than max_odom_speed allows plus this is a jump, whatever its stamps [m]",
        lo=0.0,
        hi=100.0,
        dynamic=True,
    )
    max_range: float = param(
        120.0, "Returns farther than this are dropped (the sensor's range) [m]", lo=1.0, hi=1000.0, dynamic=True
    )
    max_map_size: float = param(
        2000.0, "Largest side of the map; sweeps that would grow it further are skipped [m]", lo=10.0, hi=100_000.0
    )
    diagnostics_period: float = param(1.0, "Publish /diagnostics this often [s]", lo=0.1, hi=60.0)
    autostart: bool = param(
        True,
        "Configure and activate at start; false: stay unconfigured until a lifecycle manager "
        "(nav2_lifecycle_manager) drives the transitions",
    )
    deskew: bool = param(
        True, "Undo the motion during a sweep with the points' timestamp field and the interpolated odometry"
    )


NODE_CONFIG = OccupancyMapperConfig


class OccupancyMapperNode(ManagedNode):
    def __init__(self) -> None:
        super().__init__("occupancy_mapper")
        self.config = c = declare_config(self, OccupancyMapperConfig)
        self.mapper = OccupancyMapper(self._options(c))
        watch_config(self, OccupancyMapperConfig, lambda: self.config, self._reconfigure)
        self._poses: deque[tuple[float, Pose2D]] = deque(maxlen=2000)
        # Clouds wait here until odometry covers their stamp (like a tf message filter), so
        # that a pose is interpolated, never extrapolated, whatever order DDS delivers in.
        self._pending: deque[_Cloud] = deque(maxlen=PENDING_CLOUDS)
        self._pub = self.create_publisher(OccupancyGrid, "map", LATCHED)
        self.create_subscription(Odometry, "odom", self._guard("odom", self._on_odom), SENSOR)
        self.create_subscription(PointCloud2, "lidar_points", self._guard("cloud", self._on_cloud), SENSOR)
        self._dirty = False
        self._last: tuple[float, float, bytes] | None = None  # origin and cells last published
        self.integrated = 0
        self.deskewed = 0
        self.odometry = 0
        self.rejected = Rejections(self.get_logger().warn)
        self.cloud_rate, self.odom_rate, self.reject_rate = RateMeter(), RateMeter(), RateMeter()
        self.map_rate = RateMeter()
        self.create_timer(c.publish_period, self._guard("publish", self._publish))
        Diagnostics(self, self._health, c.diagnostics_period)
        self.tf = TfListener(self)
        self._tf_pub = self.create_publisher(TFMessage, "/tf", TF_QOS)
        self._mount_from_tf = False
        self.create_timer(MAP_TO_ODOM_PERIOD, self._guard("map_to_odom", self._publish_map_to_odom))
        self._serving = False  # active: inputs are mapped and the map and map -> odom published
        if c.autostart:
            self.autostart()

    # -- lifecycle (managed node: Nav2's lifecycle_manager, or autostart) ---------------------
    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._serving = True
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Inputs are dropped and nothing is published until activated again; the map is kept."""
        self._serving = False
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Release the map: the next activation starts a new one."""
        self._serving = False
        self.mapper = OccupancyMapper(self._options(self.config))
        self._pending.clear()
        self._poses.clear()
        self._last = None
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._serving = False
        return TransitionCallbackReturn.SUCCESS
        self.get_logger().info("mapping: waiting for lidar_points and odom")

    @staticmethod
    def _options(c: OccupancyMapperConfig) -> OccupancyOptions:
        return OccupancyOptions(
            resolution=c.resolution,
            z_min=c.z_min,
            z_max=c.z_max,
            p_hit=c.p_hit,
            p_miss=c.p_miss,
            p_min=c.p_min,
            p_max=c.p_max,
            max_free_range=c.max_free_range,
            min_range=c.min_range,
            max_range=c.max_range,
            max_size=c.max_map_size,
        )

    def _reconfigure(self, c: OccupancyMapperConfig) -> None:
        """New thresholds for the next sweeps (callbacks run on this node's one thread)."""
        self.mapper.set_options(self._options(c))
        self.config = c

    def _guard(self, what: str, callback: Callable[..., None]) -> Callable[..., None]:
        """``callback`` with every failure caught, logged per cause and counted: the edge."""

        def run(*args: object) -> None:
            try:
                callback(*args)
            except Exception as exc:  # noqa: BLE001 - no message may stop the mapper
                self.get_logger().error(
                    f"{what} callback failed: {type(exc).__name__}: {exc}", throttle_duration_sec=5.0
                )
                self._reject(f"{what}_internal_{type(exc).__name__}", f"{what}: {type(exc).__name__}")

        return run

    def _publish_map_to_odom(self) -> None:
        c = self.config
        if c.publish_map_to_odom and self._serving:
            stamp = self.get_clock().now().to_msg()
            self._tf_pub.publish(TFMessage(transforms=[transform_to_msg(c.map_frame, c.odom_frame, stamp, Planar())]))

    def _mount(self, frame: str) -> Extrinsics | None:
        """The LiDAR mount from tf (base_frame -> the cloud's frame; robot_state_publisher or the
        driver publishes it on /tf_static); None, with the cloud skipped, while it is missing."""
        try:
            m = self.tf.buffer.lookup(self.config.base_frame, frame or self.config.lidar_frame)
        except TransformError as exc:
            self._skip("tf", f"no LiDAR mount on tf ({exc})")
            return None
        if not self._mount_from_tf:
            self._mount_from_tf = True
            self.get_logger().info(f"LiDAR mount from tf: ({m.x:.3f}, {m.y:.3f}, {m.z:.3f}) m, yaw {m.yaw:.3f} rad")
        return Extrinsics(m.x, m.y, m.z, m.yaw)

    def _skip(self, cause: str, why: str) -> None:
        self._reject(cause, f"cloud skipped: {why}")

    def _reject(self, cause: str, detail: str) -> None:
        self.rejected.reject(cause, detail)
        self.reject_rate.tick()

    def _on_odom(self, msg: Odometry) -> None:
        if not self._serving:
            return
        self.odom_rate.tick()
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        p = msg.pose.pose
        pose = Pose2D(p.position.x, p.position.y, yaw_from_quaternion(p.orientation))
        if not all(math.isfinite(v) for v in (t, pose.x, pose.y, pose.yaw)):
            self._reject("odom_non_finite", "odometry with non-finite values skipped")
            return
        self.odometry += 1
        if self._poses:
            t_last, last = self._poses[-1]
            step = math.hypot(pose.x - last.x, pose.y - last.y)
            allowed = self.config.max_odom_speed * max(t - t_last, 0.0) + self.config.max_odom_jump
            if t < t_last:
                self._reject(
                    "odom_backwards", f"odometry went back in time ({t_last:.3f} -> {t:.3f} s): history restarted"
                )
                self._poses.clear()
            elif step > allowed:
                self._reject(
                    "odom_jump",
                    f"odometry jumped {step:.2f} m in {t - t_last:.3f} s (at most {allowed:.2f} m): history restarted",
                )
                self._poses.clear()
        self._poses.append((t, pose))
        self._drain()

    def _on_cloud(self, msg: PointCloud2) -> None:
        if not self._serving:
            return
        self.cloud_rate.tick()
        c = self.config
        if c.lidar_frame and msg.header.frame_id != c.lidar_frame:
            self._skip("frame", f"frame '{msg.header.frame_id}' is not the LiDAR's '{c.lidar_frame}'")
            return
        try:
            pts = cloud_from_msg(msg)
        except MessageError as exc:
            self._skip(exc.cause, str(exc))
            return
        if len(pts) == 0:
            self._skip("empty", "no points")
            return
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        rings = len(np.unique(pts["ring"])) if "ring" in (pts.dtype.names or ()) else 1
        columns = len(pts) // rings if rings and len(pts) % rings == 0 else len(pts)
        times = None
        if c.deskew and "timestamp" in (pts.dtype.names or ()):
            times = column_times(pts["timestamp"], columns, t)
            if times is None:
                self._reject(
                    "timestamps", "cloud timestamps are not one sweep near its stamp: integrated without deskewing"
                )
        self._pending.append(_Cloud(msg.header.frame_id, pts, columns, t, times))
        self._drain()

    def _drain(self) -> None:
        latest = self._poses[-1][0] if self._poses else -math.inf
        while self._pending:
            cloud = self._pending[0]
            end = cloud.stamp if cloud.times is None else max(cloud.stamp, float(cloud.times[-1]))
            if end > latest and end - latest < self.config.max_odom_gap and len(self._pending) < PENDING_CLOUDS:
                return  # odometry for this sweep is still on its way
            self._pending.popleft()
            self._integrate(cloud)

    def _integrate(self, cloud: _Cloud) -> None:
        c = self.config
        pts, t = cloud.pts, cloud.stamp
        history = list(self._poses)
        pose: Pose2D | ColumnPoses | None = None
        if cloud.times is not None:
            pose = interpolate_poses(history, cloud.times, c.max_odom_gap)
        if pose is None:
            pose = interpolate_pose(history, t, c.max_odom_gap)
        if pose is None:
            self._skip("no_odometry", f"no odometry at the cloud's stamp {t:.3f} s")
            return
        if not c.publish_map_to_odom:  # a localization node places the odometry frame in the map
            try:
                m = self.tf.buffer.lookup(c.map_frame, c.odom_frame, t)
            except TransformError as exc:
                self._skip("tf", str(exc))
                return
            if isinstance(pose, Pose2D):
                x, y = m.apply(pose.x, pose.y)
                pose = Pose2D(x, y, pose.yaw + m.yaw)
            else:
                cm, sm = math.cos(m.yaw), math.sin(m.yaw)
                pose = ColumnPoses(m.x + cm * pose.x - sm * pose.y, m.y + sm * pose.x + cm * pose.y, pose.yaw + m.yaw)
        mount = self._mount(cloud.frame)
        if mount is None:
            return
        xyz = np.column_stack([pts["x"], pts["y"], pts["z"]]).astype(np.float32)
        xyz[~np.all(np.isfinite(xyz), axis=1)] = np.nan  # inf is no better than a no-return
        try:
            self.mapper.integrate(xyz, cloud.columns, pose, mount)
        except MapTooLarge as exc:
            self._skip("map_size", str(exc))
            return
        except ValueError as exc:
            self._skip("layout", str(exc))
            return
        self._dirty = True
        self.integrated += 1
        self.deskewed += isinstance(pose, ColumnPoses)

    def _publish(self) -> None:
        if not self._dirty or not self._serving:
            return
        self._dirty = False
        grid = self.mapper.grid()
        key = (grid.origin_x, grid.origin_y, grid.data.shape[1].to_bytes(4, "little") + grid.data.tobytes())
        if key == self._last:
            return
        self._last = key
        self._pub.publish(grid_to_msg(grid, self.get_clock().now().to_msg(), self.config.map_frame))
        self.map_rate.tick()

    def _health(self) -> list[Health]:
        """Thresholds: docs/diagnostics.md (clouds >= 5/s, odometry >= 10/s, silent > 3 s / 1 s)."""
        recent = self.reject_rate.rate() * self.reject_rate.window
        level, message = summary(
            [
                stream_health("lidar_points", self.cloud_rate, MIN_CLOUD_RATE, CLOUD_SILENCE),
                stream_health("odom", self.odom_rate, MIN_ODOM_RATE, ODOM_SILENCE),
                (Level.WARN, f"{recent:.0f} inputs rejected in the last {self.reject_rate.window:g} s")
                if recent
                else (Level.OK, ""),
            ]
        )
        map_age = self.map_rate.age()
        values: dict[str, object] = {
            "clouds_per_s": self.cloud_rate.rate(),
            "odometry_per_s": self.odom_rate.rate(),
            "clouds_integrated": self.integrated,
            "clouds_deskewed": self.deskewed,
            "odometry_received": self.odometry,
            "clouds_pending": len(self._pending),
            "map_age_s": "none yet" if map_age is None else map_age,
        }
        values.update({f"rejected_{k}": v for k, v in sorted(self.rejected.counts.items())})
        return [Health.of("inputs", level, message, values)]


def main(args: list[str] | None = None) -> None:
    run_node(OccupancyMapperNode, args)


if __name__ == "__main__":
    main()
