"""Simulated B1 body: limits, acceleration, command timeout, collisions, odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mntf_common.core.grid import OCCUPIED, GridMap
from mntf_sim.core.robot import Body, RobotOptions


def room(n: int = 100) -> GridMap:
    data = np.zeros((n, n), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    return GridMap(data, 0.05, 0.0, 0.0)


def test_limits_and_acceleration() -> None:
    opts = RobotOptions()
    b = Body(room(), (1.0, 2.5, 0.0), opts)
    b.command(5.0, 0.0, 9.0)  # far over the limits
    b.step(0.02)
    assert b.state.vx == pytest.approx(opts.max_ax * 0.02)
    for _ in range(200):
        b.command(5.0, 0.0, 0.0)
        b.step(0.02)
        if b.collisions:
            break
    assert b.state.vx <= opts.max_vx + 1e-9


def test_collision_stops_and_counts() -> None:
    b = Body(room(), (2.5, 2.5, 0.0), RobotOptions())
    for _ in range(1000):
        b.command(1.0, 0.0, 0.0)
        b.step(0.02)
    assert b.collisions >= 1
    assert b.state.x <= 5.0 - 0.05 - 0.3 + 0.03  # never inside the wall band
    assert b.state.vx == 0.0 or b.collisions > 1


def test_command_timeout_and_bad_commands() -> None:
    b = Body(room(), (2.5, 2.5, 0.0), RobotOptions(cmd_timeout=0.2))
    b.command(0.5, 0.0, 0.0)
    for _ in range(100):
        b.step(0.02)
    assert b.state.vx == pytest.approx(0.0)
    with pytest.raises(ValueError, match="non-finite"):
        b.command(math.nan, 0.0, 0.0)
    with pytest.raises(ValueError, match="within"):
        Body(room(), (0.1, 0.1, 0.0), RobotOptions())


def test_odometry_without_noise_matches_motion() -> None:
    b = Body(room(), (2.5, 2.5, 0.5), RobotOptions())
    for _ in range(100):
        b.command(0.3, 0.1, 0.2)
        b.step(0.02)
    # odom starts at the identity; it is the motion expressed in the start frame.
    c, s = math.cos(-0.5), math.sin(-0.5)
    dx, dy = b.state.x - 2.5, b.state.y - 2.5
    assert b.odom.x == pytest.approx(c * dx - s * dy, abs=1e-9)
    assert b.odom.y == pytest.approx(s * dx + c * dy, abs=1e-9)
    assert b.odom.yaw == pytest.approx(b.state.yaw - 0.5, abs=1e-9)
