"""Waiting helpers for tests that talk to real node processes (always with timeouts)."""

from __future__ import annotations

import time
from pathlib import Path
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


def call(node: Node, client: Any, request: Any, timeout: float = 30.0, resend_after: float = 10.0) -> Any:
    """Send ``request`` and spin until the answer, sending it again every ``resend_after`` [s].

    Right after discovery Fast DDS can drop a response (the server's writer not yet matched to
    this client's reader, "failed to send response (timeout)"), as PlanClient documents; every
    request the tests send (plans, parameters, load/save of a bundle) is idempotent.
    """
    futures = [client.call_async(request)]
    end = time.monotonic() + timeout
    sent = time.monotonic()
    while time.monotonic() < end:
        done = [f for f in futures if f.done()]
        if done:
            for f in futures:
                if not f.done():
                    client.remove_pending_request(f)
            return done[0].result()
        if time.monotonic() - sent >= resend_after:
            futures.append(client.call_async(request))
            sent = time.monotonic()
        rclpy.spin_once(node, timeout_sec=0.05)
    for f in futures:
        client.remove_pending_request(f)
    raise TimeoutError(f"{client.srv_name} did not answer within {timeout:.0f} s ({len(futures)} sends)")


def pose_stamped(x: float, y: float, frame: str = "map") -> Any:
    """A PoseStamped at (x, y) [m] in ``frame``, identity orientation."""
    from geometry_msgs.msg import PoseStamped

    p = PoseStamped()
    p.header.frame_id = frame
    p.pose.position.x = float(x)
    p.pose.position.y = float(y)
    p.pose.orientation.w = 1.0
    return p


def wait_for_log(path: Path, text: str, timeout: float = 20.0) -> str:
    """The log file's contents once ``text`` is in them (a node's process writes its log
    asynchronously: a line logged before a service answer may reach the file after it)."""
    end = time.monotonic() + timeout
    while True:
        content = path.read_text() if path.exists() else ""
        if text in content or time.monotonic() > end:
            return content
        time.sleep(0.1)
