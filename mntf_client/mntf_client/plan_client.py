"""A PlanPath client for your own node (and the stack's explorer, CLI and tests).

Example::

    from mntf_client import PlanClient

    client = PlanClient(node, "/mntf/plan_path")
    client.wait(10.0)
    response = client.plan((1.0, 2.0), (8.5, 3.0))  # [m] in frame map
    if response.error_code == PlanPath.Response.NONE:
        follow(response.path)
    else:
        node.get_logger().warn(response.error_msg)

Two things a bare ``create_client`` gets wrong under load, done here:

- the response queue is KEEP_ALL (:data:`mntf_client.qos.SERVICE`): Fast DDS delivers every
  response to every client, and with rclpy's default depth of 10 a client among more than about
  ten busy ones loses its own;
- a request still unanswered after ``resend_after`` is sent again: right after discovery Fast
  DDS can drop a response ("failed to send response (timeout)": the server's writer was not yet
  matched to this client's reader), and plan requests are idempotent.

``call`` spins the node itself until the answer comes; a node that already spins in an
executor on another thread (the explorer) passes ``spinning=True`` and the call only waits.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.callback_groups import CallbackGroup
from rclpy.node import Node

from mntf_client.qos import SERVICE
from mntf_msgs.srv import PlanPath


class PlanClient:
    def __init__(
        self, node: Node, service: str = "/mntf/plan_path", callback_group: CallbackGroup | None = None
    ) -> None:
        self._node = node
        self._client = node.create_client(PlanPath, service, qos_profile=SERVICE, callback_group=callback_group)
        self.service = service

    def wait(self, timeout: float) -> bool:
        """Wait up to ``timeout`` [s] for the service to appear."""
        return bool(self._client.wait_for_service(timeout_sec=timeout))

    def ready(self) -> bool:
        return bool(self._client.service_is_ready())

    @staticmethod
    def request(
        start: tuple[float, float],
        goal: tuple[float, float],
        frame_id: str = "map",
        robot_radius: float = 0.0,
        timeout: float = 0.0,
        neural_only: bool = False,
    ) -> PlanPath.Request:
        """A request from ``start`` to ``goal`` [m] in ``frame_id``; 0 radius / timeout: the
        planner's parameters; ``neural_only``: no grid fallback for a network's failure."""
        req = PlanPath.Request()
        for ps, (x, y) in ((req.start, start), (req.goal, goal)):
            ps.header.frame_id = frame_id
            ps.pose.position.x = float(x)
            ps.pose.position.y = float(y)
            ps.pose.orientation.w = 1.0
        req.robot_radius = float(robot_radius)
        req.timeout = float(timeout)
        req.neural_only = bool(neural_only)
        return req

    def call(
        self,
        request: PlanPath.Request,
        timeout: float = 30.0,
        resend_after: float = 5.0,
        spinning: bool = False,
        cancelled: Callable[[], bool] = lambda: False,
    ) -> PlanPath.Response:
        """Send ``request`` and wait up to ``timeout`` [s] for the answer (TimeoutError).

        ``resend_after`` [s] (at least twice the request's own timeout, doubling after each
        resend): send it again when no answer came. ``spinning``: another thread spins the node, only wait. ``cancelled``:
        polled while waiting; when it returns True the call gives up (TimeoutError)."""
        import rclpy

        resend = max(resend_after, 2.0 * float(request.timeout))
        futures = [self._client.call_async(request)]
        sent = time.monotonic()
        deadline = sent + timeout
        while (done := next((f for f in futures if f.done()), None)) is None:
            now = time.monotonic()
            if now >= deadline or cancelled():
                for f in futures:
                    self._client.remove_pending_request(f)
                raise TimeoutError(f"{self.service} did not answer within {timeout:.1f} s")
            if now - sent >= resend:
                # The copies sent before stay pending: a planner slow under a burst answers
                # them first, and dropping them would throw that work away.
                futures.append(self._client.call_async(request))
                sent = now
                # Twice as long each time: a planner slow under a burst is not helped by
                # every client sending everything again.
                resend *= 2.0
            if spinning:
                time.sleep(0.005)
            else:
                rclpy.spin_once(self._node, timeout_sec=min(deadline - now, 0.05))
        for f in futures:
            if f is not done:
                self._client.remove_pending_request(f)
        result = done.result()
        assert result is not None
        return result

    def plan(
        self,
        start: tuple[float, float],
        goal: tuple[float, float],
        frame_id: str = "map",
        robot_radius: float = 0.0,
        timeout: float = 0.0,
    ) -> PlanPath.Response:
        """:meth:`request` then :meth:`call` (the node is spun here)."""
        return self.call(self.request(start, goal, frame_id, robot_radius, timeout))
