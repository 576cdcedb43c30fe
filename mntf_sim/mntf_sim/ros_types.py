"""Message classes and QoS by name, for the recorder and player (which handle any topic)."""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos


def message_class(msgtype: str) -> Any:
    """'sensor_msgs/msg/PointCloud2' -> the generated class; ImportError when absent."""
    parts = msgtype.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3:
        raise ImportError(f"malformed type name '{msgtype}'")
    module = importlib.import_module(f"{parts[0]}.{parts[1]}")
    try:
        return getattr(module, parts[2])
    except AttributeError:
        raise ImportError(f"type '{msgtype}' is not in {parts[0]}.{parts[1]}") from None


def installed_msg_dirs() -> list[Path]:
    """share/<pkg>/msg of every installed package that is not in rosbags' Jazzy store."""
    from ament_index_python.packages import get_packages_with_prefixes

    dirs = []
    for pkg, prefix in get_packages_with_prefixes().items():
        d = Path(prefix) / "share" / pkg / "msg"
        if pkg.startswith("mntf") and d.is_dir():
            dirs.append(d)
    return dirs


def qos_to_rosbags(profile: QoSProfile) -> Qos:
    from rosbags.interfaces import QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(0, 0)
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=int(profile.depth or 0),
        reliability=QosReliability.RELIABLE
        if profile.reliability == ReliabilityPolicy.RELIABLE
        else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL
        if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        else QosDurability.VOLATILE,
        deadline=zero,
        lifespan=zero,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=zero,
        avoid_ros_namespace_conventions=False,
    )


def qos_from_rosbags(offered: tuple[Qos, ...], depth: int = 10, reliable_depth: int = 1000) -> QoSProfile:
    """A publisher QoS that serves every subscriber the recorded publishers served.

    A reliable, volatile topic gets a deep history (``reliable_depth``): a keep-last writer
    drops a sample that a slow reader has not acknowledged once ``depth`` newer ones are
    written, so with depth 10 a loaded subscriber lost odometry in the middle of a replay. The
    writer holds samples only until every reader acknowledged them, so the depth costs memory
    only while a reader lags. Latched topics keep ``depth`` (what a late joiner receives).
    """
    from rosbags.interfaces import QosDurability, QosReliability

    reliable = bool(offered) and all(q.reliability == QosReliability.RELIABLE for q in offered)
    latched = bool(offered) and all(q.durability == QosDurability.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        depth=reliable_depth if (reliable or not offered) and not latched else depth,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE if reliable or not offered else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def subscription_qos(publisher_profiles: list[QoSProfile]) -> QoSProfile:
    """rosbag2's adaptive choice: best effort if any publisher is; latched if all are."""
    best_effort = any(p.reliability == ReliabilityPolicy.BEST_EFFORT for p in publisher_profiles)
    latched = bool(publisher_profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publisher_profiles
    )
    return QoSProfile(
        depth=100,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
