"""Listening to ``/tf`` and ``/tf_static`` into a :class:`~mntf_common.core.transforms.TransformBuffer`.

The QoS are tf2_ros's: ``/tf`` reliable, volatile, depth 100; ``/tf_static`` reliable,
transient local (every static broadcaster's latest message reaches a late listener). A
malformed transform is skipped with a throttled log line naming it. The topics are absolute,
as tf2_ros's are, unless the node remaps them.
"""

from __future__ import annotations

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from tf2_msgs.msg import TFMessage

from mntf_common.conversions import transform_from_msg
from mntf_common.core.transforms import TransformBuffer
from mntf_common.errors import TransformError

TF_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
TF_STATIC_QOS = QoSProfile(
    depth=100,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


class TfListener:
    """Fill ``buffer`` from /tf and /tf_static (the node's callbacks run it)."""

    def __init__(self, node: Node, buffer: TransformBuffer | None = None) -> None:
        self.buffer = buffer if buffer is not None else TransformBuffer()
        self._node = node
        node.create_subscription(TFMessage, "/tf", lambda m: self._take(m, False), TF_QOS)
        node.create_subscription(TFMessage, "/tf_static", lambda m: self._take(m, True), TF_STATIC_QOS)

    def _take(self, msg: TFMessage, static: bool) -> None:
        for t in msg.transforms:
            try:
                parent, child, stamp, value = transform_from_msg(t)
                self.buffer.set_transform(parent, child, stamp, value, static)
            except TransformError as exc:
                self._node.get_logger().warn(f"transform skipped: {exc}", throttle_duration_sec=5.0)
