"""player: publish a bag's topics with their original timing (``mntf replay``).

Reads any rosbag2 bag (``ros2 bag record`` MCAP or sqlite3, or this stack's own, even an
unfinished recording) through :class:`mntf_sim.core.bag.BagReader`, publishes each message's
serialised bytes unchanged on its (optionally remapped) topic with the recorded QoS, paced by
``rate``, from ``start_offset``, looping if asked, and publishes ``/clock`` with the bag's time
so that nodes with ``use_sim_time`` follow it. Topics whose types this environment lacks are
skipped with a warning. The node ends by itself when the bag is done (unless looping).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import ok, try_shutdown
from rosgraph_msgs.msg import Clock

from mntf_common.core.health import Health, Level
from mntf_common.diagnostics import Diagnostics
from mntf_common.errors import ConfigError
from mntf_common.params import declare_config, param
from mntf_common.qos import RELIABLE
from mntf_common.spinning import StopSignals
from mntf_sim.conversions import stamp_from_seconds
from mntf_sim.core.bag import BagReader
from mntf_sim.errors import BagError
from mntf_sim.ros_types import message_class, qos_from_rosbags


@dataclass(frozen=True)
class PlayerConfig:
    bag: str = param("", "Bag to play: rosbag2 directory or .mcap file (required)")
    rate: float = param(1.0, "Playback speed factor [1]", lo=0.01, hi=1000.0)
    loop: bool = param(False, "Start over at the end")
    start_offset: float = param(0.0, "Skip this much of the bag's beginning [s]", lo=0.0, hi=1e7)
    remap: tuple[str, ...] = param(("",), "Topic remaps FROM:=TO")
    topics: tuple[str, ...] = param(("",), "Only these topics (empty: all)")
    publish_clock: bool = param(True, "Publish /clock with the bag's time")
    clock_rate: float = param(100.0, "/clock messages per second while waiting [Hz]", lo=1.0, hi=1000.0)
    wait_for_subscribers: float = param(
        0.5, "Before playing, wait up to this long until every topic has a subscriber [s]", lo=0.0, hi=600.0
    )
    ack_timeout: float = param(
        5.0,
        "At the end, wait up to this long until reliable subscribers acknowledged every message [s]",
        lo=0.0,
        hi=600.0,
    )


NODE_CONFIG = PlayerConfig


def parse_remaps(items: tuple[str, ...]) -> dict[str, str]:
    out = {}
    for item in items:
        if not item:
            continue
        src, sep, dst = item.partition(":=")
        if not sep or not src or not dst:
            raise BagError(f"remap '{item}' must look like FROM:=TO")
        out["/" + src.lstrip("/")] = dst if dst.startswith("/") else "/" + dst
    return out


class PlayerNode(Node):
    def __init__(self) -> None:
        super().__init__("player")
        self.config = c = declare_config(self, PlayerConfig)
        if not c.bag:
            raise BagError("player needs a bag path")
        self.remaps = parse_remaps(c.remap)
        self.reader = BagReader(c.bag)
        if self.reader.recovered:
            self.get_logger().warn(
                f"{c.bag}: unfinished or cut recording ({self.reader.recovery_reason}), "
                "playing up to its last complete chunk"
            )
        wanted = {t if t.startswith("/") else "/" + t for t in c.topics if t}
        self._pubs: dict[str, Publisher] = {}
        for info in self.reader.topics:
            if wanted and info.name not in wanted:
                continue
            try:
                cls = message_class(info.msgtype)
            except ImportError as exc:
                self.get_logger().warn(f"skipping {info.name}: type {info.msgtype} is not available here ({exc})")
                continue
            out = self.remaps.get(info.name, info.name)
            self._pubs[info.name] = self.create_publisher(cls, out, qos_from_rosbags(info.qos))
        # Not ``_clock``: rclpy's Node keeps its ROSClock under that name.
        self._clock_pub = self.create_publisher(Clock, "/clock", RELIABLE) if c.publish_clock else None
        self.finished = threading.Event()
        self.published = 0
        self.error = ""
        self._bag_time = 0  # [ns] receive time of the last message published
        self._total = sum(t.count for t in self.reader.topics if t.name in self._pubs)
        Diagnostics(self, self._health)
        self._thread = threading.Thread(target=self._play, name="player", daemon=True)
        self._thread.start()

    def _health(self) -> list[Health]:
        """ERROR once playback stopped on a bag error; OK otherwise."""
        level, message = (Level.ERROR, self.error) if self.error else (Level.OK, "ok")
        values = {
            "bag": self.config.bag,
            "published": self.published,
            "messages_in_bag": self._total,
            "bag_time_s": self._bag_time * 1e-9,
            "finished": self.finished.is_set(),
        }
        return [Health.of("playback", level, message, values)]

    def _publish_clock(self, t_ns: int) -> None:
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=stamp_from_seconds(t_ns * 1e-9)))

    def _play(self) -> None:
        c = self.config
        try:
            deadline = time.monotonic() + c.wait_for_subscribers
            while time.monotonic() < deadline and not all(p.get_subscription_count() for p in self._pubs.values()):
                time.sleep(0.05)
            # Matching is seen here before the subscriber has seen us; give it a moment more.
            time.sleep(min(0.5, c.wait_for_subscribers))
            while ok(context=self.context):
                self._play_once()
                if not c.loop:
                    break
            self._wait_for_acks()
        except (BagError, ConfigError) as exc:
            self.error = str(exc)
            self.get_logger().error(self.error)
        finally:
            self.finished.set()

    def _wait_for_acks(self) -> None:
        # Ending the process right after the last publish drops what reliable readers have not
        # acknowledged yet (the last ~0.1 s of /odom was lost that way).
        timeout = Duration(seconds=self.config.ack_timeout)
        pubs = [*self._pubs.values(), *([self._clock_pub] if self._clock_pub is not None else [])]
        late = [p.topic_name for p in pubs if not p.wait_for_all_acked(timeout)]
        if late:
            self.get_logger().warn(f"not every subscriber acknowledged the end of {', '.join(late)}")

    def _play_once(self) -> None:
        c = self.config
        t_first: int | None = None
        wall0 = 0.0
        period = 1.0 / c.clock_rate
        for msg in self.reader.messages(list(self._pubs)):
            if not ok(context=self.context):
                return
            if t_first is None:
                t_first = msg.timestamp + int(c.start_offset * 1e9)
                wall0 = time.monotonic()
            if msg.timestamp < t_first:
                continue
            target = wall0 + (msg.timestamp - t_first) * 1e-9 / c.rate
            while (now := time.monotonic()) < target:
                # Keep /clock moving through gaps, so timers under use_sim_time keep running.
                self._publish_clock(t_first + int((now - wall0) * c.rate * 1e9))
                time.sleep(min(period, target - now))
            self._publish_clock(msg.timestamp)
            self._pubs[msg.topic].publish(msg.data)
            self.published += 1
            self._bag_time = msg.timestamp


def main(args: list[str] | None = None) -> None:
    # SIGINT and SIGTERM end the loop below (see mntf_common.spinning for why not rclpy's).
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopSignals().install()
    try:
        node = PlayerNode()
    except BagError as exc:
        rclpy.logging.get_logger("player").fatal(str(exc))
        try_shutdown()
        raise SystemExit(2) from None
    try:
        while ok() and not node.finished.is_set() and stop.requested is None:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        print(f"[player] published {node.published} messages", flush=True)
        node.destroy_node()
        try_shutdown()
    if node.error:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
