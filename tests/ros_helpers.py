"""Waiting helpers for tests that talk to real node processes (always with timeouts)."""

from __future__ import annotations

import time
from typing import Any

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile


def spin_for(node: Node, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05, executor=None)


def wait_for_message(
    node: Node, msg_type: Any, topic: str, qos: QoSProfile | int = 10, timeout: float = 20.0, supervisor: Any = None
) -> Any:
    got: list[Any] = []
    sub = node.create_subscription(msg_type, topic, got.append, qos)
    try:
        end = time.monotonic() + timeout
        while not got:
            if time.monotonic() > end:
                raise TimeoutError(f"no message on {topic} within {timeout:.0f} s")
            if supervisor is not None:
                supervisor.check()
            rclpy.spin_once(node, timeout_sec=0.1)
        return got[0]
    finally:
        node.destroy_subscription(sub)


def wait_for_service(client: Any, timeout: float = 20.0, supervisor: Any = None) -> None:
    end = time.monotonic() + timeout
    while not client.wait_for_service(timeout_sec=0.5):
        if supervisor is not None:
            supervisor.check()
        if time.monotonic() > end:
            raise TimeoutError(f"service {client.srv_name} not available within {timeout:.0f} s")


def call(node: Node, client: Any, request: Any, timeout: float = 30.0) -> Any:
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done():
        raise TimeoutError(f"{client.srv_name} did not answer within {timeout:.0f} s")
    return future.result()


def pose_stamped(x: float, y: float, frame: str = "map") -> Any:
    """A PoseStamped at (x, y) [m] in ``frame``, identity orientation."""
    from geometry_msgs.msg import PoseStamped

    p = PoseStamped()
    p.header.frame_id = frame
    p.pose.position.x = float(x)
    p.pose.position.y = float(y)
    p.pose.orientation.w = 1.0
    return p
