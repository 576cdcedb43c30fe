"""simulator: a Unitree B1 with a Hesai PandarXT-16 in a map_server world.

Publishes ``lidar_points`` (PointCloud2, Hesai driver layout, sensor-data QoS), ``odom``
(Odometry odom -> base_link, 50 Hz), ``/tf`` and ``/tf_static`` (where tf2_msgs exists),
``sim/ground_truth`` (Odometry in map) and ``sim/status`` (collisions, real-time factor), and
``/clock`` when ``publish_clock`` is set; follows ``cmd_vel`` (Twist). Stepping runs in its
own thread paced by ``real_time_factor``; callbacks only hand commands over.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.utilities import ok
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2

from mntf_common.conversions import transform_to_msg
from mntf_common.core.health import Health, Level, RateMeter, summary
from mntf_common.core.robot import ROBOT_RADIUS
from mntf_common.core.transforms import Planar
from mntf_common.core.world import load_world
from mntf_common.diagnostics import Diagnostics
from mntf_common.errors import MntfError
from mntf_common.params import declare_config, param
from mntf_common.qos import LATCHED, RELIABLE, SENSOR
from mntf_common.spinning import run_node
from mntf_msgs.msg import SimStatus
from mntf_sim.conversions import cloud_to_msg, odometry_msg, stamp_from_seconds
from mntf_sim.core.heights import load_heights
from mntf_sim.core.lidar import LidarOptions, Scene
from mntf_sim.core.robot import BodyState, RobotOptions
from mntf_sim.core.simulation import SimOptions, Simulation

try:  # absent from the PyPI wheels unless the compatibility package was built
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the environment
    TFMessage = None


@dataclass(frozen=True)
class SimulatorConfig:
    world: str = param("", "map_server world YAML (empty: the bundled default world)")
    wall_height: float = param(2.5, "Height of walls without a heights image [m]", lo=0.1, hi=20.0)
    start_x: float = param(math.nan, "Start x in map [m]; NaN picks the most open free cell")
    start_y: float = param(math.nan, "Start y in map [m]; NaN picks the most open free cell")
    start_yaw: float = param(0.0, "Start heading [rad]", lo=-math.pi, hi=math.pi)
    real_time_factor: float = param(1.0, "Simulated seconds per wall second; 0 = as fast as possible", lo=0.0, hi=100.0)
    publish_clock: bool = param(False, "Publish /clock (set use_sim_time on every other node)")
    clock_rate: float = param(
        20.0, "/clock messages per simulated second, at most one per body step [Hz]", lo=1.0, hi=500.0
    )
    physics_rate: float = param(50.0, "Body steps and odometry messages per simulated second [Hz]", lo=10.0, hi=500.0)
    azimuth_step_deg: float = param(0.18, "LiDAR azimuth step [deg]; 0.18 = the real sensor", lo=0.05, hi=30.0)
    lidar_rate: float = param(10.0, "LiDAR sweeps per second [Hz]", lo=1.0, hi=20.0)
    min_range: float = param(0.05, "LiDAR minimum range [m]", lo=0.0, hi=10.0)
    max_range: float = param(120.0, "LiDAR maximum range [m]", lo=1.0, hi=500.0)
    range_noise_std: float = param(0.0, "Gaussian range noise [m]", lo=0.0, hi=1.0)
    dropout_prob: float = param(0.0, "Probability that a return is lost [1]", lo=0.0, hi=1.0)
    motion_distortion: bool = param(
        True, "Cast each LiDAR column from the pose it fires at, as a real sensor on a moving robot; false: one pose"
    )
    lidar_x: float = param(0.25, "LiDAR mount x in base_link [m]", lo=-2.0, hi=2.0)
    lidar_y: float = param(0.0, "LiDAR mount y in base_link [m]", lo=-2.0, hi=2.0)
    lidar_z: float = param(0.55, "LiDAR mount height above the floor [m]", lo=0.05, hi=3.0)
    lidar_yaw: float = param(0.0, "LiDAR mount yaw in base_link [rad]", lo=-math.pi, hi=math.pi)
    robot_radius: float = param(ROBOT_RADIUS, "Footprint disc radius [m]", lo=0.05, hi=2.0)
    max_vx: float = param(1.2, "Forward speed limit [m/s]", lo=0.0, hi=5.0)
    max_vy: float = param(0.5, "Lateral speed limit [m/s]", lo=0.0, hi=5.0)
    max_wz: float = param(1.5, "Yaw rate limit [rad/s]", lo=0.0, hi=10.0)
    max_ax: float = param(1.5, "Forward acceleration limit [m/s^2]", lo=0.01, hi=20.0)
    max_ay: float = param(1.0, "Lateral acceleration limit [m/s^2]", lo=0.01, hi=20.0)
    max_aw: float = param(3.0, "Yaw acceleration limit [rad/s^2]", lo=0.01, hi=50.0)
    cmd_timeout: float = param(0.5, "Stop when no cmd_vel arrived for this long [s]", lo=0.05, hi=10.0)
    odom_noise: float = param(0.0, "Std of multiplicative odometry drift noise [1]", lo=0.0, hi=0.5)
    odom_origin_at_start: bool = param(
        True, "Odometry starts at (0, 0, 0); false: odom is the map frame (known initial pose)"
    )
    seed: int = param(0, "Seed of noise and dropout", lo=0, hi=2**31 - 1)
    map_frame: str = param("map", "Map frame")
    odom_frame: str = param("odom", "Odometry frame")
    base_frame: str = param("base_link", "Robot base frame")
    lidar_frame: str = param("hesai_lidar", "LiDAR frame (the Hesai driver's)")


NODE_CONFIG = SimulatorConfig


def sim_options(c: SimulatorConfig) -> SimOptions:
    return SimOptions(
        physics_rate=c.physics_rate,
        lidar=LidarOptions(
            azimuth_step_deg=c.azimuth_step_deg,
            rate_hz=c.lidar_rate,
            min_range=c.min_range,
            max_range=c.max_range,
            range_noise_std=c.range_noise_std,
            dropout_prob=c.dropout_prob,
            mount_x=c.lidar_x,
            mount_y=c.lidar_y,
            mount_z=c.lidar_z,
            mount_yaw=c.lidar_yaw,
        ),
        robot=RobotOptions(
            radius=c.robot_radius,
            max_vx=c.max_vx,
            max_vy=c.max_vy,
            max_wz=c.max_wz,
            max_ax=c.max_ax,
            max_ay=c.max_ay,
            max_aw=c.max_aw,
            cmd_timeout=c.cmd_timeout,
            odom_noise=c.odom_noise,
            odom_at_start=c.odom_origin_at_start,
            seed=c.seed,
        ),
        seed=c.seed,
        motion_distortion=c.motion_distortion,
    )


def default_world_path() -> str:
    from ament_index_python.packages import get_package_share_directory

    return str(Path(get_package_share_directory("mntf_sim")) / "worlds" / "default.yaml")


class SimulatorNode(Node):
    def __init__(self) -> None:
        super().__init__("simulator")
        self.config = c = declare_config(self, SimulatorConfig)
        world = load_world(c.world or default_world_path())
        scene = Scene(world.grid, load_heights(world.grid, world.yaml_path, c.wall_height))
        start = None if math.isnan(c.start_x) or math.isnan(c.start_y) else (c.start_x, c.start_y, c.start_yaw)
        t0 = 0.0 if c.publish_clock else time.time()
        try:
            self.sim = Simulation(scene, sim_options(c), start, t0=t0)
        except ValueError as exc:
            raise MntfError(str(exc)) from exc
        self._lock = threading.Lock()
        self._cloud_pub = self.create_publisher(PointCloud2, "lidar_points", SENSOR)
        self._odom_pub = self.create_publisher(Odometry, "odom", RELIABLE)
        self._truth_pub = self.create_publisher(Odometry, "sim/ground_truth", RELIABLE)
        self._status_pub = self.create_publisher(SimStatus, "sim/status", RELIABLE)
        self._clock_pub = self.create_publisher(Clock, "/clock", RELIABLE) if c.publish_clock else None
        self._tf_pub = self.create_publisher(TFMessage, "/tf", RELIABLE) if TFMessage else None
        if TFMessage:
            static = self.create_publisher(TFMessage, "/tf_static", LATCHED)
            x, y, z, yaw = self.sim.lidar_in_base()
            static.publish(
                TFMessage(
                    transforms=[
                        transform_to_msg(c.base_frame, c.lidar_frame, stamp_from_seconds(t0), Planar(x, y, z, yaw))
                    ]
                )
            )
            self._static_pub = static
        else:
            self.get_logger().warn("tf2_msgs is not available: /tf and /tf_static are not published")
        self.create_subscription(Twist, "cmd_vel", self._on_cmd, RELIABLE)
        self._stop = threading.Event()
        self._rtf = 0.0
        self.collision_rate, self.failure_rate = RateMeter(), RateMeter()
        Diagnostics(self, self._health)
        self._thread = threading.Thread(target=self._run, name="sim", daemon=True)
        b = self.sim.body.state
        self.get_logger().info(
            f"simulating {world.name} from ({b.x:.2f}, {b.y:.2f}, {b.yaw:.2f}); "
            f"LiDAR {self.sim.opts.lidar.points_per_sweep} points per sweep at {c.lidar_rate:.0f} Hz; "
            f"real-time factor {c.real_time_factor or 'max'}"
        )
        self._thread.start()

    def _on_cmd(self, msg: Twist) -> None:
        try:
            with self._lock:
                self.sim.body.command(msg.linear.x, msg.linear.y, msg.angular.z)
        except ValueError as exc:
            self.get_logger().warn(f"cmd_vel ignored: {exc}", throttle_duration_sec=2.0)

    def _run(self) -> None:
        c = self.config
        sim = self.sim
        wall0 = time.monotonic()
        sim0 = sim.time
        rate_mark = (wall0, sim0)
        seen = sim.body.collisions
        # Every node on sim time wakes for each /clock message, and rclpy's Python executors
        # spend about a millisecond per wake: at one per 50 Hz body step and RTF 2 that was the
        # largest CPU cost of the idle planner and explorer. gazebo_ros publishes 10 Hz.
        clock_period = 1.0 / c.clock_rate
        next_clock = -math.inf
        while not self._stop.is_set() and ok(context=self.context):
            with self._lock:
                sweep_due = sim.step()
                now = sim.time
                state = BodyState(**vars(sim.body.state))
                odom = BodyState(**vars(sim.body.odom))
                hits = sim.body.collisions
            if hits != seen:
                seen = hits
                self.collision_rate.tick()
                self.get_logger().warn(
                    f"collision {hits}: a step into an obstacle was refused at ({state.x:.2f}, {state.y:.2f}) m, "
                    f"heading {math.degrees(state.yaw):.0f} deg",
                    throttle_duration_sec=1.0,
                )
            stamp = stamp_from_seconds(now)
            try:
                if self._clock_pub is not None and now >= next_clock - 1e-9:
                    self._clock_pub.publish(Clock(clock=stamp))
                    next_clock = next_clock + clock_period if next_clock + clock_period > now else now + clock_period
                self._odom_pub.publish(odometry_msg(odom, stamp, c.odom_frame, c.base_frame))
                self._truth_pub.publish(odometry_msg(state, stamp, c.map_frame, c.base_frame))
                if self._tf_pub is not None:
                    self._tf_pub.publish(
                        TFMessage(
                            transforms=[
                                transform_to_msg(
                                    c.odom_frame, c.base_frame, stamp, Planar(odom.x, odom.y, 0.0, odom.yaw)
                                )
                            ]
                        )
                    )
                if sweep_due:
                    pts = sim.sweep()  # the sweep that ends now, stamped with its first column's time
                    self._cloud_pub.publish(cloud_to_msg(pts, stamp_from_seconds(sim.sweep_start), c.lidar_frame))
                    self._publish_status(stamp, state)
            except Exception as exc:  # noqa: BLE001 - shutting down while publishing
                if not ok(context=self.context):
                    return
                self.failure_rate.tick()
                self.get_logger().error(f"simulation step failed: {exc}", throttle_duration_sec=2.0)
            wall = time.monotonic()
            if wall - rate_mark[0] >= 0.5:
                self._rtf = (now - rate_mark[1]) / (wall - rate_mark[0])
                rate_mark = (wall, now)
            if c.real_time_factor > 0:
                delay = wall0 + (now - sim0) / c.real_time_factor - wall
                if delay > 0:
                    self._stop.wait(delay)

    def _health(self) -> list[Health]:
        """Thresholds (docs/diagnostics.md): WARN on a collision in the last 5 s or a real-time
        factor below 80 % of the one asked for; ERROR when a step failed in the last 5 s."""
        c = self.config
        parts = []
        if self.collision_rate.rate():
            parts.append((Level.WARN, "collision in the last 5 s"))
        if c.real_time_factor > 0 and self._rtf < 0.8 * c.real_time_factor:
            parts.append((Level.WARN, f"real-time factor {self._rtf:.2f}, asked for {c.real_time_factor:g}"))
        if self.failure_rate.rate():
            parts.append((Level.ERROR, "a simulation step failed in the last 5 s"))
        level, message = summary(parts)
        values = {
            "collisions": self.sim.body.collisions,
            "real_time_factor": self._rtf,
            "sim_time_s": self.sim.time,
            "sweeps": self.sim.sweeps,
            "step_failures": self.failure_rate.total,
        }
        return [Health.of("simulation", level, message, values)]

    def _publish_status(self, stamp: Time, state: BodyState) -> None:
        msg = SimStatus()
        msg.header.stamp = stamp
        msg.header.frame_id = self.config.map_frame
        msg.ground_truth.position.x = state.x
        msg.ground_truth.position.y = state.y
        msg.ground_truth.orientation.z = math.sin(state.yaw / 2)
        msg.ground_truth.orientation.w = math.cos(state.yaw / 2)
        msg.collision_count = self.sim.body.collisions
        msg.real_time_factor = float(self._rtf)
        msg.sweeps = self.sim.sweeps
        self._status_pub.publish(msg)

    def destroy_node(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    run_node(SimulatorNode, args, fatal=(MntfError,))


if __name__ == "__main__":
    main()
