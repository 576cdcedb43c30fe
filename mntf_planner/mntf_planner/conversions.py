"""Conversions between planner messages and the planner core's types."""

from __future__ import annotations

import numpy as np

from mntf_common.core.grid import GridMap
from mntf_mapping.conversions import labels_from_msg
from mntf_msgs.msg import NavGraph, RoomArray, RoomLabels
from mntf_planner.core.hierarchical import DoorNode, RoomLayout, align_labels


def layout_from_msgs(labels: RoomLabels, rooms: RoomArray, graph: NavGraph, grid: GridMap) -> RoomLayout:
    """The segmenter's output (labels, rooms, graph) on the cells of ``grid``.

    Raises MessageError when the labels are malformed, ValueError when of another resolution.
    """
    lab = labels_from_msg(labels, np.uint16)  # the message's buffer: no map-sized copy
    origin = (float(labels.info.origin.position.x), float(labels.info.origin.position.y))
    aligned = align_labels(lab, origin, float(labels.info.resolution), grid)
    doors = tuple(
        DoorNode(int(n.id), float(n.position.x), float(n.position.y), tuple(int(r) for r in n.room_ids))
        for n in graph.nodes
    )
    return RoomLayout(aligned, doors, {int(r.id): int(r.subnetwork_id) for r in rooms.rooms})
