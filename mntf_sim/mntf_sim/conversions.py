"""PointCloud2 in the Hesai driver's layout <-> structured numpy arrays; odometry messages."""

from __future__ import annotations

import array
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from sensor_msgs.msg import PointCloud2, PointField

from mntf_common.conversions import quaternion_from_yaw
from mntf_sim.core.lidar import POINT_DTYPE
from mntf_sim.core.robot import BodyState

_FIELD_TYPES = {
    np.dtype("<f4"): PointField.FLOAT32,
    np.dtype("<u2"): PointField.UINT16,
    np.dtype("<f8"): PointField.FLOAT64,
}


def stamp_from_seconds(t: float) -> Time:
    sec = math.floor(t)
    return Time(sec=int(sec), nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def seconds_from_stamp(stamp: Time) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def cloud_to_msg(points: npt.NDArray[np.void], stamp: Time, frame_id: str) -> PointCloud2:
    msg = PointCloud2()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height = 1
    msg.width = int(len(points))
    layout: Mapping[str, tuple[Any, ...]] = POINT_DTYPE.fields or {}
    msg.fields = [
        PointField(name=name, offset=int(layout[name][1]), datatype=_FIELD_TYPES[layout[name][0]], count=1)
        for name in POINT_DTYPE.names or ()
    ]
    msg.is_bigendian = False
    msg.point_step = POINT_DTYPE.itemsize
    msg.row_step = msg.point_step * msg.width
    msg.is_dense = False
    msg.data = array.array("B", np.ascontiguousarray(points, dtype=POINT_DTYPE).tobytes())
    return msg


def odometry_msg(state: BodyState, stamp: Time, frame_id: str, child_frame_id: str) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = float(state.x)
    msg.pose.pose.position.y = float(state.y)
    msg.pose.pose.orientation = quaternion_from_yaw(state.yaw)
    msg.twist.twist.linear.x = float(state.vx)
    msg.twist.twist.linear.y = float(state.vy)
    msg.twist.twist.angular.z = float(state.wz)
    return msg
