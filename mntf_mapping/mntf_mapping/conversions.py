"""Messages of the high level: rooms, navigation graph, room labels and RViz markers."""

from __future__ import annotations

import array
import math

import cv2
import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Point32
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from mntf_common.errors import MessageError
from mntf_mapping.core.graph import room_bbox
from mntf_mapping.core.pipeline import RoomGraph
from mntf_msgs.msg import GraphEdge, GraphNode, NavGraph, Room, RoomArray, RoomLabels


def _colour(i: int, alpha: float = 0.5) -> ColorRGBA:
    # Golden-angle hues: neighbouring ids get clearly different colours.
    h = (i * 0.618033988749895) % 1.0
    r, g, b = (
        float(v)
        for v in cv2.cvtColor(np.array([[[int(h * 179), 200, 230]]], dtype=np.uint8), cv2.COLOR_HSV2RGB)[0, 0] / 255.0
    )
    return ColorRGBA(r=r, g=g, b=b, a=alpha)


def room_polygon(rg: RoomGraph, rid: int) -> list[Point32]:
    """The room's outline (``Room.outline``) as map-frame points at cell centres."""
    seg = rg.segmentation
    grid = seg.grid
    res = grid.resolution
    off_r, off_c = seg.offset
    return [
        Point32(
            x=float(grid.origin_x + (col - off_c + 0.5) * res),
            y=float(grid.origin_y + (row - off_r + 0.5) * res),
            z=0.0,
        )
        for row, col in seg.rooms[rid].outline.tolist()
    ]


def rooms_msg(rg: RoomGraph, stamp: Time, frame_id: str = "map") -> RoomArray:
    msg = RoomArray()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    res = rg.segmentation.grid.resolution
    doors_of: dict[int, list[int]] = {}
    for d in rg.doors:
        for r in d.rooms:
            doors_of.setdefault(r, []).append(d.id)
    for rid, room in sorted(rg.segmentation.rooms.items()):
        m = Room()
        m.id = rid
        m.confirmed = room.confirmed
        m.polygon.points = room_polygon(rg, rid)
        b = room_bbox(rg.segmentation, rid)
        m.bbox_min = Point(x=b.xmin, y=b.ymin, z=0.0)
        m.bbox_max = Point(x=b.xmax, y=b.ymax, z=0.0)
        m.cell_count = room.area_cells
        m.area = float(room.area_cells * res * res)
        m.entry_point_ids = sorted(doors_of.get(rid, []))
        m.subnetwork_id = int(rg.subnetworks.get(rid, -1))
        msg.rooms.append(m)
    return msg


def graph_msg(rg: RoomGraph, stamp: Time, frame_id: str = "map") -> NavGraph:
    msg = NavGraph()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    for d in rg.doors:
        msg.nodes.append(GraphNode(id=d.id, position=Point(x=d.x, y=d.y, z=0.0), room_ids=list(d.rooms), width=d.width))
    for e in rg.edges:
        msg.edges.append(
            GraphEdge(
                from_id=e.a,
                to_id=e.b,
                room_id=e.room,
                subnetwork_id=int(rg.subnetworks.get(e.room, -1)),
                travel_time=float(e.travel_time),
                length=float(e.length),
                cost_source=GraphEdge.COST_PREDICTED if e.predicted else GraphEdge.COST_ESTIMATED,
            )
        )
    return msg


def labels_msg(rg: RoomGraph, stamp: Time, frame_id: str = "map") -> RoomLabels:
    grid = rg.segmentation.grid
    msg = RoomLabels()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.info.resolution = float(grid.resolution)
    msg.info.width = grid.cols
    msg.info.height = grid.rows
    msg.info.origin.position.x = float(grid.origin_x)
    msg.info.origin.position.y = float(grid.origin_y)
    msg.info.origin.orientation.w = 1.0
    msg.data = array.array("H", np.clip(rg.segmentation.labels, 0, 65535).astype(np.uint16).tobytes())
    return msg


def labels_from_msg(msg: RoomLabels, dtype: type[np.integer] = np.int32) -> np.ndarray:
    """RoomLabels -> (rows, cols) room ids; MessageError when the data does not fill the header.

    ``dtype`` ``np.uint16``: the message's own buffer, not copied (on a large map a copy as
    int32 is 45 MB more for every update); its owner must not change the message then."""
    h, w = int(msg.info.height), int(msg.info.width)
    raw = msg.data
    flat = np.frombuffer(raw, dtype=np.uint16) if isinstance(raw, array.array) else np.asarray(raw, dtype=np.uint16)
    if flat.size != h * w:
        raise MessageError(f"room labels carry {flat.size} cells, the header says {w} x {h}", "size")
    out = flat.reshape(h, w)
    return out if dtype is np.uint16 else out.astype(dtype)


def markers_msg(rg: RoomGraph, stamp: Time, frame_id: str = "map", max_cubes: int = 20_000) -> MarkerArray:
    """Room colours (cell cubes every 0.2 m, sparser where that would be more than
    ``max_cubes``: each cube is a Python message, and a 20,000 m^2 map at 0.2 m would be half a
    million of them), entry points, edges and their weights."""
    out = MarkerArray()
    out.markers.append(Marker(action=Marker.DELETEALL))
    seg = rg.segmentation
    grid = seg.grid
    res = grid.resolution
    rooms = Marker()
    rooms.header.stamp, rooms.header.frame_id = stamp, frame_id
    rooms.ns, rooms.id, rooms.type = "rooms", 0, Marker.CUBE_LIST
    labelled = int(np.count_nonzero(seg.labels))
    step = max(1, int(round(0.2 / res)), math.ceil(math.sqrt(labelled / max(max_cubes, 1))))
    rooms.scale.x = rooms.scale.y = step * res
    rooms.scale.z = 0.01
    rooms.pose.orientation.w = 1.0
    sub = seg.labels[::step, ::step]
    rr, cc = np.nonzero(sub)
    for r, c in zip(rr, cc, strict=True):
        x, y = grid.cell_to_world(r * step, c * step)
        rooms.points.append(Point(x=float(x), y=float(y), z=0.0))
        rid = int(sub[r, c])
        rooms.colors.append(_colour(rid, 0.8 if seg.rooms[rid].confirmed else 0.35))
    out.markers.append(rooms)
    nodes = Marker()
    nodes.header = rooms.header
    nodes.ns, nodes.id, nodes.type = "entry_points", 1, Marker.SPHERE_LIST
    nodes.scale.x = nodes.scale.y = nodes.scale.z = 0.3
    nodes.pose.orientation.w = 1.0
    nodes.color = ColorRGBA(r=1.0, g=0.2, b=0.1, a=1.0)
    pos = {}
    for d in rg.doors:
        pos[d.id] = Point(x=d.x, y=d.y, z=0.1)
        nodes.points.append(pos[d.id])
    out.markers.append(nodes)
    edges = Marker()
    edges.header = rooms.header
    edges.ns, edges.id, edges.type = "edges", 2, Marker.LINE_LIST
    edges.scale.x = 0.04
    edges.pose.orientation.w = 1.0
    edges.color = ColorRGBA(r=0.1, g=0.3, b=1.0, a=0.8)
    for i, e in enumerate(rg.edges):
        edges.points += [pos[e.a], pos[e.b]]
        t = Marker()
        t.header = rooms.header
        t.ns, t.id, t.type = "edge_weights", 100 + i, Marker.TEXT_VIEW_FACING
        t.pose.position = Point(x=(pos[e.a].x + pos[e.b].x) / 2, y=(pos[e.a].y + pos[e.b].y) / 2, z=0.3)
        t.pose.orientation.w = 1.0
        t.scale.z = 0.25
        t.color = ColorRGBA(r=0.0, g=0.0, b=0.0, a=1.0)
        t.text = f"{e.travel_time:.1f}s" + ("" if e.predicted else "~")
        out.markers.append(t)
    out.markers.append(edges)
    return out
