"""Conversions between nav_msgs/geometry_msgs messages and mntf_common's numpy types."""

from __future__ import annotations

import array
import hashlib
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, PoseStamped, Quaternion, TransformStamped
from nav_msgs.msg import MapMetaData, OccupancyGrid, Path
from sensor_msgs.msg import PointCloud2, PointField

from mntf_common.core.grid import GridMap
from mntf_common.core.transforms import Planar
from mntf_common.errors import GridError, MessageError, TransformError

_NUMPY_TYPES = {
    PointField.INT8: "i1",
    PointField.UINT8: "u1",
    PointField.INT16: "<i2",
    PointField.UINT16: "<u2",
    PointField.INT32: "<i4",
    PointField.UINT32: "<u4",
    PointField.FLOAT32: "<f4",
    PointField.FLOAT64: "<f8",
}


def grid_from_msg(msg: OccupancyGrid) -> GridMap:
    """OccupancyGrid -> GridMap; raises GridError for empty or inconsistent grids."""
    w, h = int(msg.info.width), int(msg.info.height)
    if w == 0 or h == 0:
        raise GridError(f"occupancy grid has size {w} x {h}")
    if len(msg.data) != w * h:
        raise GridError(f"occupancy grid holds {len(msg.data)} cells, header says {w} x {h}")
    q = msg.info.origin.orientation
    if abs(yaw_from_quaternion(q)) > 1e-6:
        raise GridError("rotated occupancy grid origins are not supported")
    raw = msg.data
    flat = np.frombuffer(raw, dtype=np.int8) if isinstance(raw, array.array) else np.asarray(raw, dtype=np.int8)
    data = flat.reshape(h, w).copy()
    # The message carries float32: 0.05 arrives as 0.0500000007; 7 digits recover the intent.
    resolution = float(f"{msg.info.resolution:.7g}")
    return GridMap(data, resolution, msg.info.origin.position.x, msg.info.origin.position.y)


def grid_digest(info: MapMetaData, data: object, dtype: type = np.int8) -> str:
    """Digest of a grid message's content and placement (not its stamp): equal digests, same
    grid. A robot standing still makes the mapper republish the same map (and the segmenter the
    same labels); consumers skip those."""
    head = repr((info.width, info.height, round(info.resolution, 9), info.origin.position.x, info.origin.position.y))
    return hashlib.sha1(head.encode() + np.asarray(data, dtype=dtype).tobytes()).hexdigest()


def map_digest(msg: OccupancyGrid) -> str:
    """:func:`grid_digest` of an OccupancyGrid."""
    return grid_digest(msg.info, msg.data)


def grid_to_msg(grid: GridMap, stamp: Time, frame_id: str = "map") -> OccupancyGrid:
    msg = OccupancyGrid()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.info.map_load_time = stamp
    msg.info.resolution = float(grid.resolution)
    msg.info.width = grid.cols
    msg.info.height = grid.rows
    msg.info.origin.position.x = float(grid.origin_x)
    msg.info.origin.position.y = float(grid.origin_y)
    msg.info.origin.orientation.w = 1.0
    # array.array from bytes is far faster than a list of ints for large maps.
    msg.data = array.array("b", grid.data.astype(np.int8).tobytes())
    return msg


def yaw_from_quaternion(q: Quaternion) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quaternion_from_yaw(yaw: float) -> Quaternion:
    q = Quaternion()
    q.z = math.sin(yaw / 2.0)
    q.w = math.cos(yaw / 2.0)
    return q


def pose_xy(pose: Pose) -> tuple[float, float]:
    return float(pose.position.x), float(pose.position.y)


def path_to_msg(points: np.ndarray, stamp: Time, frame_id: str = "map") -> Path:
    """(N, 2) polyline [m] -> nav_msgs/Path with headings along the path."""
    msg = Path()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    n = len(points)
    for i in range(n):
        ps = PoseStamped()
        ps.header = msg.header
        ps.pose.position.x = float(points[i, 0])
        ps.pose.position.y = float(points[i, 1])
        j = min(i + 1, n - 1)
        k = j - 1 if j == i else i
        yaw = math.atan2(points[j, 1] - points[k, 1], points[j, 0] - points[k, 0]) if n > 1 else 0.0
        ps.pose.orientation = quaternion_from_yaw(yaw)
        msg.poses.append(ps)
    return msg


def path_from_msg(msg: Path) -> np.ndarray:
    return np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses], dtype=float).reshape(-1, 2)


def cloud_from_msg(msg: PointCloud2, required: tuple[str, ...] = ("x", "y", "z")) -> np.ndarray:
    """Decode any little-endian PointCloud2 into a structured array with its own field layout.

    Every inconsistency a sender can put in the header (fields past ``point_step``, duplicate
    names, sizes the data does not hold) is a MessageError naming it, never a numpy error."""
    if msg.is_bigendian:
        raise MessageError("big-endian point clouds are not supported", "big_endian")
    names = [f.name for f in msg.fields]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise MessageError(f"point cloud has duplicate fields {dupes}", "fields")
    missing = [n for n in required if n not in names]
    if missing:
        raise MessageError(f"point cloud lacks the fields {missing} (has {sorted(names)})", "fields")
    unknown = [f.name for f in msg.fields if f.datatype not in _NUMPY_TYPES]
    if unknown:
        raise MessageError(f"point cloud fields {unknown} have unknown datatypes", "fields")
    step = int(msg.point_step)
    if step <= 0:
        raise MessageError(f"point cloud point_step is {step}", "point_step")
    formats = []
    for f in msg.fields:
        count = max(int(f.count), 1)
        size = np.dtype(_NUMPY_TYPES[f.datatype]).itemsize * count
        if f.offset + size > step:
            raise MessageError(
                f"point cloud field '{f.name}' (offset {f.offset}, {size} bytes) lies past point_step {step}",
                "point_step",
            )
        formats.append(_NUMPY_TYPES[f.datatype] if count == 1 else (_NUMPY_TYPES[f.datatype], (count,)))
    n = int(msg.width) * int(msg.height)
    if len(msg.data) < n * step:
        raise MessageError(f"point cloud data holds {len(msg.data)} bytes, {n} points of {step} need more", "size")
    try:
        dtype = np.dtype(
            {"names": names, "formats": formats, "offsets": [int(f.offset) for f in msg.fields], "itemsize": step}
        )
    except (TypeError, ValueError) as exc:
        raise MessageError(f"point cloud field layout is not usable ({exc})", "fields") from None
    raw = msg.data
    buf = raw.tobytes() if isinstance(raw, array.array) else bytes(raw)
    return np.frombuffer(buf, dtype=dtype, count=n)


def transform_from_msg(t: TransformStamped) -> tuple[str, str, float, Planar]:
    """(parent, child, stamp [s], planar transform); TransformError for a rotation out of the
    plane beyond 1 degree (the buffer keeps yaw only) or a quaternion that is not one."""
    q = t.transform.rotation
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if not math.isfinite(norm) or abs(norm - 1.0) > 1e-3:
        raise TransformError(f"{t.header.frame_id} -> {t.child_frame_id}: rotation is not a unit quaternion")
    roll = math.atan2(2 * (q.w * q.x + q.y * q.z), 1 - 2 * (q.x * q.x + q.y * q.y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (q.w * q.y - q.z * q.x))))
    if abs(roll) > math.radians(1.0) or abs(pitch) > math.radians(1.0):
        raise TransformError(
            f"{t.header.frame_id} -> {t.child_frame_id}: roll {math.degrees(roll):.1f} deg, pitch "
            f"{math.degrees(pitch):.1f} deg; only planar transforms are supported"
        )
    v = t.transform.translation
    stamp = t.header.stamp.sec + 1e-9 * t.header.stamp.nanosec
    return t.header.frame_id, t.child_frame_id, stamp, Planar(v.x, v.y, v.z, yaw_from_quaternion(q))


def transform_to_msg(parent: str, child: str, stamp: Time, value: Planar) -> TransformStamped:
    t = TransformStamped()
    t.header.stamp = stamp
    t.header.frame_id = parent
    t.child_frame_id = child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = value.x, value.y, value.z
    t.transform.rotation = quaternion_from_yaw(value.yaw)
    return t
