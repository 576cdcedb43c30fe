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
from mntf_common.qos import SERVICE
from mntf_msgs.srv import PlanPath


class PlanClient:
    """PlanPath client with a response queue deep enough for a busy planner.

    Fast DDS delivers every service response to every client of the service, and a client
    drops the others' only when it takes them (rmw_fastrtps#559): with rclpy's default depth
    of 10, a client among more than ~10 busy ones loses its own response when ten others'
    arrive before its executor runs. :data:`mntf_common.qos.SERVICE` (KEEP_ALL) keeps them.
    Your own clients of ``plan_path`` should use it too.
    """

    def __init__(self, node: Node, service: str = "/mntf/plan_path") -> None:
        self._node = node
        self._client = node.create_client(PlanPath, service, qos_profile=SERVICE)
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

    def call(self, request: PlanPath.Request, timeout: float = 30.0, resend_after: float = 5.0) -> PlanPath.Response:
        """Call and wait (spinning ``node``'s default context) for the response.

        A request still unanswered after ``resend_after`` [s] (at least twice the request's
        own timeout) is sent again: right after discovery Fast DDS can drop the response
        ("failed to send response (timeout): client will not receive response", the server's
        writer not yet matched to this client's reader), and plan requests are idempotent.
        """
        import rclpy

        resend = max(resend_after, 2.0 * float(request.timeout))
        future = self._client.call_async(request)
        sent = time.monotonic()
        deadline = sent + timeout
        while not future.done():
            now = time.monotonic()
            if now >= deadline:
                self._client.remove_pending_request(future)
                raise TimeoutError(f"{self.service} did not answer within {timeout:.1f} s")
            if now - sent >= resend:
                self._client.remove_pending_request(future)
                future, sent = self._client.call_async(request), now
            rclpy.spin_until_future_complete(self._node, future, timeout_sec=min(deadline - now, 0.5))
        result = future.result()
        assert result is not None
        return result

    def plan(self, start: tuple[float, float], goal: tuple[float, float], **kw: float) -> PlanPath.Response:
        return self.call(self.request(start, goal, **kw))  # type: ignore[arg-type]
