"""recorder: write chosen topics (or all) to a rosbag2-compatible MCAP bag (``mntf record``).

Subscribes raw (no deserialisation) with QoS adapted to each topic's publishers, stamps each
message with its receive time (sim time under ``use_sim_time``), and writes through
:class:`mntf_sim.core.bag.BagWriter` (temporary directory renamed on close, flushed every
``flush_period``). Topics whose types this environment lacks are skipped with a warning.
"""

from __future__ import annotations

import signal
from dataclasses import dataclass
from functools import partial

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import try_shutdown

from mntf_common.core.health import Health, Level, RateMeter
from mntf_common.diagnostics import Diagnostics
from mntf_common.errors import ConfigError
from mntf_common.params import declare_config, param
from mntf_common.spinning import StopSignals, spin
from mntf_sim.core.bag import BagWriter, typestore_with
from mntf_sim.errors import BagError
from mntf_sim.ros_types import installed_msg_dirs, message_class, qos_to_rosbags, subscription_qos


@dataclass(frozen=True)
class RecorderConfig:
    output: str = param("", "Bag directory to create (required)")
    topics: tuple[str, ...] = param(("",), "Topics to record; empty or [''] with all_topics records everything")
    all_topics: bool = param(False, "Record every topic seen (except rosout and parameter events)")
    flush_period: float = param(1.0, "Close and flush the open chunk this often [s]", lo=0.05, hi=60.0)
    compress: bool = param(False, "zstd-compress MCAP chunks")
    discovery_period: float = param(0.5, "Look for new publishers this often [s]", lo=0.05, hi=10.0)


NODE_CONFIG = RecorderConfig
SKIP = ("/rosout", "/parameter_events")


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("recorder")
        self.config = c = declare_config(self, RecorderConfig)
        if not c.output:
            raise BagError("recorder needs an output bag path")
        self._wanted = {t if t.startswith("/") else "/" + t for t in c.topics if t}
        if not self._wanted and not c.all_topics:
            raise BagError("recorder needs topics or all_topics")
        self.writer = BagWriter(c.output, typestore_with(installed_msg_dirs()), c.flush_period, c.compress)
        if self.writer.moved_aside is not None:
            self.get_logger().warn(
                f"an unfinished recording was at {self.writer.partial}: kept as {self.writer.moved_aside} "
                "(mntf replay plays it up to its last chunk)"
            )
        self._subs: dict[str, object] = {}
        self._skipped: set[str] = set()
        self.message_rate, self.failure_rate = RateMeter(), RateMeter()
        Diagnostics(self, self._health)
        self.create_timer(c.discovery_period, self._discover)
        self._discover()
        self.get_logger().info(f"recording to {self.writer.partial} (renamed to {self.writer.final} on close)")

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped or topic in SKIP:
                continue
            if self._wanted and topic not in self._wanted:
                continue
            msgtype = types[0]
            try:
                cls = message_class(msgtype)
                infos = self.get_publishers_info_by_topic(topic)
                if not infos:
                    continue
                qos = subscription_qos([i.qos_profile for i in infos])
                self.writer.add_topic(topic, msgtype, [qos_to_rosbags(i.qos_profile) for i in infos])
            except (ImportError, BagError) as exc:
                self.get_logger().warn(f"not recording {topic}: {exc}")
                self._skipped.add(topic)
                continue
            self._subs[topic] = self.create_subscription(cls, topic, partial(self._on_message, topic), qos, raw=True)
            self.get_logger().info(f"recording {topic} [{msgtype}]")

    def _on_message(self, topic: str, data: bytes) -> None:
        self.message_rate.tick()
        try:
            self.writer.write(topic, self.get_clock().now().nanoseconds, data)
        except Exception as exc:  # noqa: BLE001 - a full disk must not kill the node silently
            self.failure_rate.tick()
            self.get_logger().error(f"cannot write {topic}: {exc}", throttle_duration_sec=2.0)

    def _health(self) -> list[Health]:
        """ERROR when a write failed in the last 5 s (a full disk); WARN while no topic records."""
        if self.failure_rate.rate():
            level, message = Level.ERROR, "writes failed in the last 5 s"
        elif not self._subs:
            level, message = Level.WARN, "no topic to record found yet"
        else:
            level, message = Level.OK, "ok"
        values = {
            "bag": str(self.writer.partial),
            "topics": len(self._subs),
            "messages_written": self.writer.count,
            "messages_per_s": self.message_rate.rate(),
            "write_failures": self.failure_rate.total,
        }
        return [Health.of("recording", level, message, values)]

    def close(self) -> None:
        path = self.writer.close()
        # After Ctrl-C the context is gone and /rosout with it: print, do not log.
        print(f"[recorder] wrote {self.writer.count} messages to {path}", flush=True)


def main(args: list[str] | None = None) -> None:
    # A Ctrl-C or SIGTERM while the node starts would leave the bag it just opened under its
    # temporary name, unclosed: both wait (blocked) until the node exists and are taken then.
    stop_signals = {signal.SIGINT, signal.SIGTERM}
    signal.pthread_sigmask(signal.SIG_BLOCK, stop_signals)
    # SIGINT and SIGTERM (a supervisor, docker stop) end the spin loop and close the bag.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopSignals().install(stop_signals)
    try:
        node = RecorderNode()
    except (BagError, ConfigError) as exc:
        rclpy.logging.get_logger("recorder").fatal(str(exc))
        try_shutdown()
        raise SystemExit(2) from None
    try:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, stop_signals)
        spin(node, stop=stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # A second signal (a supervisor escalating to SIGTERM on a loaded machine) must not
        # interrupt the close: the bag would stay under its temporary name without its index.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        node.close()
        node.destroy_node()
        try_shutdown()


if __name__ == "__main__":
    main()
