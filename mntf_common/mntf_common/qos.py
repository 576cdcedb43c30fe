"""QoS profiles of the stack (design notes section 4)."""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

# /map and other latched state: late joiners get the latest message.
LATCHED = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
# Commands, plans, status: reliable, volatile.
RELIABLE = QoSProfile(
    depth=10,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# Sensor streams (LiDAR, odometry): best effort, as drivers publish them.
SENSOR = qos_profile_sensor_data

# Services, on the server and on every client: rclpy's default keeps the last 10 requests (or
# responses). A server's request reader then drops what a burst brings beyond its depth, and
# since Fast DDS delivers every response to every client's reader (each client discards the
# others' only when it takes them, rmw_fastrtps#559), a client among more than ~10 busy ones
# loses its own response under the others'. KEEP_ALL keeps them all (reliable flow control
# slows the sender instead); depth is unused with KEEP_ALL.
SERVICE = QoSProfile(
    depth=256,
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
