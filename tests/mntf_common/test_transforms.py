"""The tf buffer without ROS: chains, interpolation, Time(0), errors."""

from __future__ import annotations

import math

import pytest

from mntf_common.core.transforms import Planar, TransformBuffer
from mntf_common.errors import TransformError


def _tree() -> TransformBuffer:
    buf = TransformBuffer(cache_time=10.0, tolerance=0.05)
    buf.set_transform("map", "odom", 0.0, Planar(1.0, 0.0, 0.0, 0.0))
    buf.set_transform("map", "odom", 2.0, Planar(1.0, 0.0, 0.0, 0.0))
    buf.set_transform("odom", "base_link", 0.0, Planar(0.0, 0.0, 0.0, 0.0))
    buf.set_transform("odom", "base_link", 1.0, Planar(2.0, 0.0, 0.0, math.pi / 2))
    buf.set_transform("base_link", "hesai_lidar", 0.0, Planar(0.2, 0.0, 0.5, 0.0), static=True)
    return buf


def test_chain_composes_and_interpolates() -> None:
    buf = _tree()
    half = buf.lookup("map", "base_link", 0.5)
    assert (half.x, half.y, half.yaw) == pytest.approx((2.0, 0.0, math.pi / 4))
    lidar = buf.lookup("map", "hesai_lidar", 1.0)  # base_link at (3, 0) facing +y: the mount is ahead, +y
    assert (lidar.x, lidar.y, lidar.z, lidar.yaw) == pytest.approx((3.0, 0.2, 0.5, math.pi / 2))
    back = buf.lookup("hesai_lidar", "map", 1.0)  # the inverse
    ident = back.compose(lidar)
    assert (ident.x, ident.y, ident.z, ident.yaw) == pytest.approx((0.0, 0.0, 0.0, 0.0), abs=1e-12)
    # Siblings through their common ancestor.
    assert buf.lookup("odom", "hesai_lidar", 1.0).x == pytest.approx(2.0)


def test_latest_common_time_and_stale_or_missing_frames() -> None:
    buf = _tree()
    latest = buf.lookup("map", "base_link")  # Time(0): odom->base_link ends at 1.0 s
    assert latest.x == pytest.approx(3.0)
    assert buf.latest_stamp("map", "base_link") == pytest.approx(1.0)
    with pytest.raises(TransformError, match=r"odom -> base_link: no transform at 1.500 s"):
        buf.lookup("map", "base_link", 1.5)
    assert buf.lookup("map", "base_link", 1.04).x == pytest.approx(3.0)  # within the tolerance
    with pytest.raises(TransformError, match="no transform from 'camera' to 'map'"):
        buf.lookup("map", "camera", 0.0)


def test_yaw_interpolates_the_short_way_and_bad_transforms_are_refused() -> None:
    buf = TransformBuffer()
    buf.set_transform("odom", "base_link", 0.0, Planar(0.0, 0.0, 0.0, math.radians(170)))
    buf.set_transform("odom", "base_link", 1.0, Planar(0.0, 0.0, 0.0, math.radians(-170)))
    assert abs(buf.lookup("odom", "base_link", 0.5).yaw) == pytest.approx(math.pi)
    with pytest.raises(TransformError, match="non-finite"):
        buf.set_transform("odom", "base_link", 2.0, Planar(float("nan"), 0.0, 0.0, 0.0))
    with pytest.raises(TransformError, match="loop"):
        buf.set_transform("base_link", "odom", 2.0, Planar())
    with pytest.raises(TransformError, match="same frame"):
        buf.set_transform("odom", "odom", 2.0, Planar())


def test_history_is_bounded_and_out_of_order_stamps_are_kept_in_order() -> None:
    buf = TransformBuffer(cache_time=1.0)
    for i in range(100):
        buf.set_transform("odom", "base_link", i * 0.1, Planar(float(i), 0.0, 0.0, 0.0))
    with pytest.raises(TransformError):
        buf.lookup("odom", "base_link", 0.0)  # dropped: older than cache_time
    buf.set_transform("odom", "base_link", 9.85, Planar(100.0, 0.0, 0.0, 0.0))  # late arrival between two
    assert buf.lookup("odom", "base_link", 9.85).x == pytest.approx(100.0)
    assert buf.lookup("odom", "base_link", 9.9).x == pytest.approx(99.0)
