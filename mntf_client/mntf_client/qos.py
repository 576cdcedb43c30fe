"""The QoS of mntf's services, on the server and on every client.

rclpy's default keeps the last 10 requests (or responses). A server's request reader then drops
what a burst brings beyond its depth, and since Fast DDS delivers every response to every
client's reader (each client discards the others' only when it takes them, rmw_fastrtps#559),
a client among more than about ten busy ones loses its own response under the others'.
KEEP_ALL keeps them all: reliable flow control slows a sender instead of dropping (depth is
unused with KEEP_ALL).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

SERVICE = QoSProfile(
    depth=256,
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
