"""Spinning a node so that Ctrl-C and SIGTERM stop it promptly and cleanly.

The nodes start rclpy with ``SignalHandlerOptions.NO`` (rclpy's own handler shuts the context
down under the executor, which it reports as an error during a clean stop) and take SIGINT and
SIGTERM themselves (:class:`StopSignals`): the first one only asks the spin loop to return, so
no exception can land inside rclpy. A KeyboardInterrupt raised while rclpy converts a received
message into its Python object (Python runs signal handlers between any two bytecodes, the
message constructor included) comes out of ``take_message`` as a RuntimeError "Unable to convert
call argument" and killed the node with a traceback instead of a clean stop. A second signal
(a supervisor losing patience with a callback that does not return) raises KeyboardInterrupt.

``Executor.spin`` waits without a timeout, and Python notices a signal only when the main
thread returns from C: a node that receives nothing (the simulator with no ``cmd_vel``, any node
on sim time once the clock stopped) did not notice it until the supervisor escalated to SIGTERM
or SIGKILL. Waiting at most ``wake_period`` fixes that.
"""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterable
from types import FrameType
from typing import TypeVar

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import ok, try_shutdown

from mntf_common.errors import ConfigError

N = TypeVar("N", bound=Node)


class StopSignals:
    """SIGINT and SIGTERM: the first asks the spin loop to return, a second one interrupts.

    Python calls the handler in the main thread; only a flag is set, so that the signal cannot
    break whatever the main thread was doing (rclpy building a message, a bag being written).
    """

    def __init__(self) -> None:
        self.requested: str | None = None  # name of the first stop signal, None until one came

    def install(self, signals: Iterable[int] = (signal.SIGINT, signal.SIGTERM)) -> StopSignals:
        for sig in signals:
            signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        if self.requested is not None:
            raise KeyboardInterrupt(f"second stop signal {name}")
        self.requested = name


def spin(
    node: Node,
    executor: Executor | None = None,
    wake_period: float = 0.25,
    stop: StopSignals | None = None,
) -> None:
    """``rclpy.spin`` that returns to Python at least every ``wake_period`` [s, wall].

    It returns when the context shuts down or when ``stop`` saw a stop signal.
    """
    ex = executor if executor is not None else SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    try:
        while ok(context=node.context) and (stop is None or stop.requested is None):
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

    rclpy is started with ``SignalHandlerOptions.NO`` and SIGINT / SIGTERM only ask the spin
    loop to return (:class:`StopSignals`); one received while the node is built stops it right
    after. A node that cannot start (a ConfigError from its parameters, or one of ``fatal``)
    logs one line naming the problem and exits with code 2.
    ``executor`` picks one for the built node (default: single-threaded); ``on_exit`` runs
    before the node is destroyed (the explorer stops the robot).
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopSignals().install()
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
        spin(node, ex, stop=stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if on_exit is not None:
            on_exit(node)
        if ex is not None:
            ex.shutdown()
        node.destroy_node()
        try_shutdown()
