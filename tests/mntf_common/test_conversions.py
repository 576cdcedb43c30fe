"""Message conversions, without rclpy.init."""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from nav_msgs.msg import OccupancyGrid

from mntf_common.conversions import (
    grid_from_msg,
    grid_to_msg,
    path_from_msg,
    path_to_msg,
    quaternion_from_yaw,
    yaw_from_quaternion,
)
from mntf_common.core.grid import GridMap
from mntf_common.errors import GridError


def test_grid_round_trip() -> None:
    data = np.array([[-1, 0, 100], [0, 0, 50]], np.int8)
    msg = grid_to_msg(GridMap(data, 0.05, 1.5, -2.0), Time(sec=3))
    assert (msg.info.width, msg.info.height) == (3, 2)
    assert msg.header.frame_id == "map"
    back = grid_from_msg(msg)
    assert np.array_equal(back.data, data)
    assert back.resolution == 0.05
    assert (back.origin_x, back.origin_y) == (1.5, -2.0)


def test_empty_and_inconsistent_grids_are_refused() -> None:
    with pytest.raises(GridError, match="size 0 x 0"):
        grid_from_msg(OccupancyGrid())
    msg = OccupancyGrid()
    msg.info.width, msg.info.height = 3, 3
    msg.data = [0, 0]
    with pytest.raises(GridError, match="holds 2 cells"):
        grid_from_msg(msg)


def test_path_round_trip_and_headings() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    msg = path_to_msg(pts, Time())
    assert np.allclose(path_from_msg(msg), pts)
    assert yaw_from_quaternion(msg.poses[0].pose.orientation) == pytest.approx(0.0)
    assert yaw_from_quaternion(msg.poses[1].pose.orientation) == pytest.approx(math.pi / 2)


@pytest.mark.parametrize("yaw", [-3.0, -1.0, 0.0, 0.5, 3.1])
def test_yaw_quaternion(yaw: float) -> None:
    assert yaw_from_quaternion(quaternion_from_yaw(yaw)) == pytest.approx(yaw)
