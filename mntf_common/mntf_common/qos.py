"""QoS profiles of the stack (design notes section 4)."""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

from mntf_client.qos import SERVICE as SERVICE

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

# Services, on the server and on every client: SERVICE, KEEP_ALL (why: mntf_client.qos),
# defined in mntf_client, which a user's node depends on alone, and re-exported above.
