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

from collections.abc import Callable
from typing import TypeVar

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import ok, try_shutdown

from mntf_common.errors import ConfigError

N = TypeVar("N", bound=Node)


def spin(node: Node, executor: Executor | None = None, wake_period: float = 0.25) -> None:
    """``rclpy.spin`` that returns to Python at least every ``wake_period`` [s, wall]."""
    ex = executor if executor is not None else SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    try:
        while ok(context=node.context):
            ex.spin_once(timeout_sec=wake_period)
    finally:
        ex.remove_node(node)
        if executor is None:
            ex.shutdown()


def run_node(
    make: Callable[[], N],
    args: list[str] | None = None,
    executor: Callable[[N], Executor | None] | None = None,
    on_exit: Callable[[N], None] | None = None,
    fatal: tuple[type[Exception], ...] = (),
) -> None:
    """Every node's ``main``: init, build, spin until Ctrl-C / SIGTERM / shutdown, clean up.

    rclpy is started with ``SignalHandlerOptions.NO`` so that SIGINT raises KeyboardInterrupt
    here instead of shutting the context down under the executor (which rclpy reports as an
    RCLError during a clean stop). A node that cannot start (a ConfigError from its
    parameters, or one of ``fatal``) logs one line naming the problem and exits with code 2.
    ``executor`` picks one for the built node (default: single-threaded); ``on_exit`` runs
    before the node is destroyed (the explorer stops the robot).
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    refused: tuple[type[Exception], ...] = (ConfigError, *fatal)
    try:
        node = make()
    except refused as exc:
        rclpy.logging.get_logger("mntf").fatal(str(exc))
        try_shutdown()
        raise SystemExit(2) from None
    except KeyboardInterrupt:
        try_shutdown()
        return
    ex = executor(node) if executor is not None else None
    try:
        spin(node, ex)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if on_exit is not None:
            on_exit(node)
        if ex is not None:
            ex.shutdown()
        node.destroy_node()
        try_shutdown()
