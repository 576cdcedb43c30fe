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

# Services: rclpy's default keeps only 10 requests (or responses) queued, so a burst of
# concurrent clients beyond that loses requests. Keep a deep queue.
SERVICE = QoSProfile(
    depth=256,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
