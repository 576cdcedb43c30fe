"""A small synchronous client of the planner's services, for the CLI, tests and users.

Example (from your own node)::

    client = PlanClient(node, "/mntf/plan_path")
    client.wait(10.0)
    response = client.plan((1.0, 2.0), (8.5, 3.0))
    if response.error_code == PlanPath.Response.NONE:
        follow(response.path)
    else:
        node.get_logger().warn(response.error_msg)
"""

from __future__ import annotations

import time

from rclpy.node import Node

from mntf_common.conversions import quaternion_from_yaw
from mntf_msgs.srv import PlanPath


class PlanClient:
    def __init__(self, node: Node, service: str = "/mntf/plan_path") -> None:
        self._node = node
        self._client = node.create_client(PlanPath, service)
        self.service = service

    def wait(self, timeout: float) -> bool:
        return bool(self._client.wait_for_service(timeout_sec=timeout))

    @staticmethod
    def request(
        start: tuple[float, float],
        goal: tuple[float, float],
        frame_id: str = "map",
        robot_radius: float = 0.0,
        timeout: float = 0.0,
    ) -> PlanPath.Request:
        req = PlanPath.Request()
        for ps, (x, y) in ((req.start, start), (req.goal, goal)):
            ps.header.frame_id = frame_id
            ps.pose.position.x = float(x)
            ps.pose.position.y = float(y)
            ps.pose.orientation = quaternion_from_yaw(0.0)
        req.robot_radius = float(robot_radius)
        req.timeout = float(timeout)
        return req

    def call(self, request: PlanPath.Request, timeout: float = 30.0) -> PlanPath.Response:
        """Call and wait (spinning ``node``'s default context) for the response."""
        import rclpy

        future = self._client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self._client.remove_pending_request(future)
                raise TimeoutError(f"{self.service} did not answer within {timeout:.1f} s")
            rclpy.spin_until_future_complete(self._node, future, timeout_sec=min(remaining, 0.5))
        result = future.result()
        assert result is not None
        return result

    def plan(self, start: tuple[float, float], goal: tuple[float, float], **kw: float) -> PlanPath.Response:
        return self.call(self.request(start, goal, **kw))  # type: ignore[arg-type]
