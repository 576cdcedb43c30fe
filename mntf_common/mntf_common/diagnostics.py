"""``/diagnostics`` for every node: its :class:`~mntf_common.core.health.Health` items at 1 Hz.

The node hands a function that returns its current health items; this module turns them into a
``diagnostic_msgs/DiagnosticArray`` (one DiagnosticStatus per item, named ``"<node>: <item>"``,
``hardware_id`` the node's fully qualified name) and publishes it on the absolute topic
``/diagnostics`` (where diagnostic_aggregator and rqt_robot_monitor read) on a steady-clock
timer, so that it keeps reporting when simulated time stands still. A report function that
raises is itself reported, as an ERROR item, instead of stopping the node's diagnostics.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node

from mntf_common.core.health import Health, Level
from mntf_common.qos import RELIABLE

DIAGNOSTICS_PERIOD = 1.0  # [s] REP 107's usual rate


def health_to_msg(item: Health, node_name: str, hardware_id: str) -> DiagnosticStatus:
    return DiagnosticStatus(
        level=bytes([int(item.level)]),
        name=f"{node_name}: {item.name}",
        message=item.message,
        hardware_id=hardware_id,
        values=[KeyValue(key=k, value=v) for k, v in item.values],
    )


class Diagnostics:
    """Publish ``report()`` on /diagnostics every ``period`` seconds of wall time."""

    def __init__(self, node: Node, report: Callable[[], Sequence[Health]], period: float = DIAGNOSTICS_PERIOD) -> None:
        self._node = node
        self._report = report
        self._pub = node.create_publisher(DiagnosticArray, "/diagnostics", RELIABLE)
        self._timer = node.create_timer(period, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish(self) -> None:
        try:
            items = list(self._report())
        except Exception as exc:  # noqa: BLE001 - a broken report is itself a health problem
            items = [Health("diagnostics", Level.ERROR, f"report failed: {type(exc).__name__}: {exc}")]
        name, hw = self._node.get_name(), self._node.get_fully_qualified_name()
        msg = DiagnosticArray(status=[health_to_msg(i, name, hw) for i in items])
        msg.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(msg)
