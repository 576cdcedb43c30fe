"""Simulated Unitree B1 base: a velocity-limited, acceleration-limited planar body.

The B1 walks omnidirectionally, but its drivers take ``cmd_vel`` (Twist) with forward ``vx``,
lateral ``vy`` and yaw rate ``wz``; all three are followed with the limits below (defaults in
the range of the B1's walking gait). The footprint is a disc of ``radius``; a step that would
bring the disc into an obstacle cell (occupied, or unknown: the outside of a building) is not
taken, the body stops, and ``collisions`` counts it. Odometry integrates the same motion with
optional multiplicative drift noise (default none), starting at the initial pose (or, with
``odom_at_start`` False, expressed in the map frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from mntf_common.core.grid import GridMap
from mntf_common.core.robot import ROBOT_RADIUS


@dataclass(frozen=True)
class RobotOptions:
    radius: float = ROBOT_RADIUS  # [m] footprint disc
    max_vx: float = 1.2  # [m/s] forward (B1 walks up to about 1.8 m/s; 1.2 is a safe gait)
    max_vy: float = 0.5  # [m/s] lateral
    max_wz: float = 1.5  # [rad/s]
    max_ax: float = 1.5  # [m/s^2]
    max_ay: float = 1.0  # [m/s^2]
    max_aw: float = 3.0  # [rad/s^2]
    cmd_timeout: float = 0.5  # [s] stop when no command arrived for this long
    odom_noise: float = 0.0  # [1] std of multiplicative noise on odometry increments
    odom_at_start: bool = True  # odom frame at the start pose (a real robot); False: at the map origin
    seed: int = 0


@dataclass
class BodyState:
    x: float  # [m] frame map
    y: float  # [m]
    yaw: float  # [rad]
    vx: float = 0.0  # [m/s] body frame
    vy: float = 0.0  # [m/s]
    wz: float = 0.0  # [rad/s]


def _approach(v: float, target: float, max_delta: float) -> float:
    return v + max(-max_delta, min(max_delta, target - v))


class Body:
    """The B1's planar state, stepped at a fixed rate."""

    def __init__(self, grid: GridMap, start: tuple[float, float, float], opts: RobotOptions) -> None:
        self.opts = opts
        self.grid = grid
        solid = (grid.data >= 50) | (grid.data < 0)
        # [m] distance from each cell centre to the nearest solid cell centre
        self._edt: npt.NDArray[np.float64] = np.asarray(
            ndimage.distance_transform_edt(~solid) * grid.resolution, dtype=np.float64
        )
        self.state = BodyState(*start)
        # With odom_at_start False the odom frame is the map frame: a known initial pose, which
        # makes maps built from odometry line up with the world for evaluation.
        self.odom = BodyState(0.0, 0.0, 0.0) if opts.odom_at_start else BodyState(*start)
        self.collisions = 0
        self.distance = 0.0  # [m] travelled
        self._cmd = (0.0, 0.0, 0.0)
        self._cmd_age = math.inf
        self._rng = np.random.default_rng(opts.seed)
        if not self.fits(start[0], start[1]):
            raise ValueError(f"start pose ({start[0]:.2f}, {start[1]:.2f}) m is within {opts.radius} m of an obstacle")

    def fits(self, x: float, y: float) -> bool:
        r, c = self.grid.world_to_cell(x, y)
        if not self.grid.in_bounds(r, c):
            return False
        # Nearest obstacle face is about half a cell closer than its centre.
        return bool(self._edt[int(r), int(c)] - 0.5 * self.grid.resolution >= self.opts.radius)

    def command(self, vx: float, vy: float, wz: float) -> None:
        o = self.opts
        vals = (vx, vy, wz)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"non-finite velocity command {vals}")
        self._cmd = (
            max(-o.max_vx, min(o.max_vx, vx)),
            max(-o.max_vy, min(o.max_vy, vy)),
            max(-o.max_wz, min(o.max_wz, wz)),
        )
        self._cmd_age = 0.0

    def step(self, dt: float) -> bool:
        """Advance ``dt`` [s]; returns False when the step was refused (a collision)."""
        o, s = self.opts, self.state
        self._cmd_age += dt
        tx, ty, tw = self._cmd if self._cmd_age <= o.cmd_timeout else (0.0, 0.0, 0.0)
        vx = _approach(s.vx, tx, o.max_ax * dt)
        vy = _approach(s.vy, ty, o.max_ay * dt)
        wz = _approach(s.wz, tw, o.max_aw * dt)
        c, sn = math.cos(s.yaw), math.sin(s.yaw)
        nx = s.x + (c * vx - sn * vy) * dt
        ny = s.y + (sn * vx + c * vy) * dt
        nyaw = math.atan2(math.sin(s.yaw + wz * dt), math.cos(s.yaw + wz * dt))
        moved = math.hypot(nx - s.x, ny - s.y)
        if moved > 0 and not self.fits(nx, ny):
            # The translation is refused and the body stops; a disc turning on the spot never
            # touches anything, so the rotation of this step still happens (the B1 can turn
            # in place against a wall), which lets a controller steer away.
            self.collisions += 1
            s.vx = s.vy = 0.0
            s.yaw, s.wz = nyaw, wz
            self._cmd = (0.0, 0.0, self._cmd[2])
            od = self.odom
            od.yaw = math.atan2(math.sin(od.yaw + wz * dt), math.cos(od.yaw + wz * dt))
            od.vx, od.vy, od.wz = 0.0, 0.0, wz
            return False
        s.x, s.y, s.yaw, s.vx, s.vy, s.wz = nx, ny, nyaw, vx, vy, wz
        self.distance += moved
        # Odometry: the same body-frame increments, optionally with drift noise.
        k = 1.0 + (self._rng.normal(0.0, o.odom_noise, 3) if o.odom_noise > 0 else np.zeros(3))
        od = self.odom
        dxb, dyb, dth = vx * dt * k[0], vy * dt * k[1], wz * dt * k[2]
        oc, osn = math.cos(od.yaw), math.sin(od.yaw)
        od.x += oc * dxb - osn * dyb
        od.y += osn * dxb + oc * dyb
        od.yaw = math.atan2(math.sin(od.yaw + dth), math.cos(od.yaw + dth))
        od.vx, od.vy, od.wz = vx, vy, wz
        return True
