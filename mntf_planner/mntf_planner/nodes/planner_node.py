"""planner: serves mntf_msgs/srv/PlanPath and nav_msgs/srv/GetPlan (paper Sec. IV.D).

Wiring only: parameters -> PlannerOptions, ``map`` -> Planner.set_map, service requests ->
Planner.plan, PlanningError -> error code + error_msg. Callbacks are reentrant on a
multi-threaded executor so that many clients are served at once; the core's state is swapped
atomically on map updates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rclpy
from nav_msgs.msg import OccupancyGrid, Path
from nav_msgs.srv import GetPlan
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from mntf_common.conversions import grid_from_msg, path_to_msg
from mntf_common.errors import GridError
from mntf_common.params import declare_config, param
from mntf_common.qos import LATCHED, RELIABLE
from mntf_msgs.srv import PlanPath
from mntf_planner.conversions import request_xy
from mntf_planner.core.codes import PlanErrorCode
from mntf_planner.core.planner import Planner, PlannerOptions, PlanOutcome
from mntf_planner.errors import PlanningError


@dataclass(frozen=True)
class PlannerNodeConfig:
    robot_radius: float = param(0.30, "Robot disc radius used to validate paths [m]", lo=0.0, hi=3.0)
    nominal_speed: float = param(1.0, "Speed converting path length to travel time [m/s]", lo=0.01, hi=10.0)
    timeout: float = param(5.0, "Default per-request planning time limit [s]", lo=0.01, hi=600.0)
    smooth: bool = param(True, "Shortcut grid paths where the clearance check allows")
    frame_id: str = param("map", "Frame the planner plans in; requests in other frames are refused")
    worker_threads: int = param(4, "Threads serving requests concurrently", lo=1, hi=64)


NODE_CONFIG = PlannerNodeConfig


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__("planner")
        self.config = declare_config(self, PlannerNodeConfig)
        c = self.config
        self._planner = Planner(PlannerOptions(c.robot_radius, c.nominal_speed, c.timeout, c.smooth))
        self._map_group = MutuallyExclusiveCallbackGroup()
        self._service_group = ReentrantCallbackGroup()
        self.create_subscription(OccupancyGrid, "map", self._on_map, LATCHED, callback_group=self._map_group)
        self._path_pub = self.create_publisher(Path, "plan", RELIABLE)
        self.create_service(PlanPath, "plan_path", self._on_plan_path, callback_group=self._service_group)
        self.create_service(GetPlan, "get_plan", self._on_get_plan, callback_group=self._service_group)
        self.get_logger().info(f"planner ready (robot radius {c.robot_radius:.2f} m), waiting for a map")

    def _on_map(self, msg: OccupancyGrid) -> None:
        try:
            grid = grid_from_msg(msg)
        except GridError as exc:
            self.get_logger().error(f"map skipped: {exc}", throttle_duration_sec=5.0)
            return
        first = self._planner.grid is None
        self._planner.set_map(grid)
        if first:
            self.get_logger().info(f"map received: {grid.cols} x {grid.rows} cells at {grid.resolution} m")

    def _plan(self, start_msg, goal_msg, radius: float, timeout: float) -> PlanOutcome:  # type: ignore[no-untyped-def]
        start = request_xy(start_msg, self.config.frame_id, "start")
        goal = request_xy(goal_msg, self.config.frame_id, "goal")
        return self._planner.plan(start, goal, radius, timeout)

    def _on_plan_path(self, request: PlanPath.Request, response: PlanPath.Response) -> PlanPath.Response:
        stamp = self.get_clock().now().to_msg()
        try:
            out = self._plan(request.start, request.goal, request.robot_radius, request.timeout)
        except PlanningError as exc:
            response.error_code = int(exc.code)
            response.error_msg = str(exc)
            response.path.header.frame_id = self.config.frame_id
            response.path.header.stamp = stamp
            self.get_logger().warn(f"plan refused ({exc.code.name}): {exc}", throttle_duration_sec=1.0)
            return response
        except Exception as exc:  # noqa: BLE001 - a service must answer, never crash the node
            response.error_code = int(PlanErrorCode.UNKNOWN)
            response.error_msg = f"internal error: {type(exc).__name__}: {exc}"
            self.get_logger().error(response.error_msg, throttle_duration_sec=1.0)
            return response
        response.path = path_to_msg(out.points, stamp, self.config.frame_id)
        response.error_code = int(PlanErrorCode.NONE)
        response.planning_time = float(out.planning_time)
        response.path_length = float(out.length)
        response.travel_time = float(out.travel_time)
        response.room_sequence = [int(r) for r in out.room_sequence]
        response.segment_count = int(out.segment_count)
        response.fallback_segments = [int(i) for i in out.fallback_segments]
        response.planner = out.planner
        self._path_pub.publish(response.path)
        return response

    def _on_get_plan(self, request: GetPlan.Request, response: GetPlan.Response) -> GetPlan.Response:
        # GetPlan has no error field: an empty path means failure (nav_msgs convention).
        stamp = self.get_clock().now().to_msg()
        response.plan.header.frame_id = self.config.frame_id
        response.plan.header.stamp = stamp
        try:
            out = self._plan(request.start, request.goal, 0.0, 0.0)
        except PlanningError as exc:
            self.get_logger().warn(f"GetPlan refused ({exc.code.name}): {exc}", throttle_duration_sec=1.0)
            return response
        except Exception as exc:  # noqa: BLE001
            self.get_logger().error(f"GetPlan internal error: {exc}", throttle_duration_sec=1.0)
            return response
        response.plan = path_to_msg(np.asarray(out.points), stamp, self.config.frame_id)
        return response


def main(args: list[str] | None = None) -> None:
    # SIGINT raises KeyboardInterrupt here instead of shutting the context down under the
    # executor (which rclpy reports as an RCLError during a clean stop).
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = PlannerNode()
    executor = MultiThreadedExecutor(num_threads=node.config.worker_threads)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
