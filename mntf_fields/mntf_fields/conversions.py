"""Conversions between trainer messages and RViz markers."""

from __future__ import annotations

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from mntf_msgs.msg import SubnetworkStatus, SubnetworkStatusArray

_COLOURS = {
    SubnetworkStatus.STATE_WAITING: ColorRGBA(r=0.6, g=0.6, b=0.6, a=0.9),
    SubnetworkStatus.STATE_TRAINING: ColorRGBA(r=1.0, g=0.6, b=0.0, a=0.9),
    SubnetworkStatus.STATE_TRAINED: ColorRGBA(r=0.1, g=0.7, b=0.2, a=0.9),
    SubnetworkStatus.STATE_FAILED: ColorRGBA(r=0.9, g=0.1, b=0.1, a=0.9),
}


def subnetwork_markers(status: SubnetworkStatusArray) -> MarkerArray:
    """Each subnetwork's bounding box (grey waiting, orange training, green trained, red
    failed) with its id and loss as text."""
    arr = MarkerArray()
    clear = Marker()
    clear.header, clear.action = status.header, Marker.DELETEALL
    arr.markers.append(clear)
    for s in status.subnetworks:
        box = Marker()
        box.header = status.header
        box.ns, box.id, box.type, box.action = "subnetworks", int(s.id), Marker.LINE_STRIP, Marker.ADD
        box.scale.x = 0.05
        box.pose.orientation.w = 1.0
        box.color = _COLOURS.get(s.state, _COLOURS[SubnetworkStatus.STATE_WAITING])
        x0, y0, x1, y1 = s.bbox_min.x, s.bbox_min.y, s.bbox_max.x, s.bbox_max.y
        box.points = [Point(x=x, y=y, z=0.05) for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0))]
        arr.markers.append(box)
        label = Marker()
        label.header = status.header
        label.ns, label.id, label.type, label.action = (
            "subnetwork_labels",
            int(s.id),
            Marker.TEXT_VIEW_FACING,
            Marker.ADD,
        )
        label.pose.position.x, label.pose.position.y, label.pose.position.z = x0 + 0.3, y1 - 0.3, 0.3
        label.pose.orientation.w = 1.0
        label.scale.z = 0.3
        label.color = box.color
        label.text = f"net {s.id}: {s.iterations} it, loss {s.loss:.3g}"
        arr.markers.append(label)
    return arr
