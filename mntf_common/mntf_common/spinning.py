"""Spinning a node so that Ctrl-C and SIGTERM stop it promptly.

The nodes start rclpy with ``SignalHandlerOptions.NO`` so that SIGINT raises KeyboardInterrupt
in the main thread (rclpy's own handler shuts the context down under the executor, which it
reports as an error during a clean stop). Python runs that handler only when the main thread
returns from C, and ``Executor.spin`` waits without a timeout: a node that receives nothing (the
simulator with no ``cmd_vel``, any node on sim time once the clock stopped) did not notice the
signal until the supervisor escalated to SIGTERM or SIGKILL (the simulator always did; a
recorder killed before it closes leaves its bag unindexed). Waiting at most ``wake_period``
fixes both.
"""

from __future__ import annotations

import rclpy
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node


def spin(node: Node, executor: Executor | None = None, wake_period: float = 0.25) -> None:
    """``rclpy.spin`` that returns to Python at least every ``wake_period`` [s, wall]."""
    ex = executor if executor is not None else SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    try:
        while rclpy.ok(context=node.context):
            ex.spin_once(timeout_sec=wake_period)
    finally:
        ex.remove_node(node)
        if executor is None:
            ex.shutdown()
