"""Conversions between planner messages and the planner core's types."""

from __future__ import annotations

from geometry_msgs.msg import PoseStamped

from mntf_common.conversions import pose_xy
from mntf_common.core.grid import GridMap
from mntf_mapping.conversions import labels_from_msg
from mntf_msgs.msg import NavGraph, RoomArray, RoomLabels
from mntf_planner.core.hierarchical import DoorNode, RoomLayout, align_labels
from mntf_planner.errors import WrongFrame


def request_xy(pose: PoseStamped, frame_id: str, which: str) -> tuple[float, float]:
    """(x, y) [m] of a request pose; refuses poses in a frame other than ``frame_id``.

    An empty frame id is taken as ``frame_id`` (Nav2 does the same for GetPlan clients).
    """
    frame = pose.header.frame_id.lstrip("/")
    if frame and frame != frame_id:
        raise WrongFrame(
            f"{which} is in frame '{pose.header.frame_id}', the planner plans in '{frame_id}' and has no transform"
        )
    return pose_xy(pose.pose)


def layout_from_msgs(labels: RoomLabels, rooms: RoomArray, graph: NavGraph, grid: GridMap) -> RoomLayout:
    """The segmenter's output (labels, rooms, graph) on the cells of ``grid``.

    Raises MessageError when the labels are malformed, ValueError when of another resolution.
    """
    lab = labels_from_msg(labels)
    origin = (float(labels.info.origin.position.x), float(labels.info.origin.position.y))
    aligned = align_labels(lab, origin, float(labels.info.resolution), grid)
    doors = tuple(
        DoorNode(int(n.id), float(n.position.x), float(n.position.y), tuple(int(r) for r in n.room_ids))
        for n in graph.nodes
    )
    return RoomLayout(aligned, doors, {int(r.id): int(r.subnetwork_id) for r in rooms.rooms})
