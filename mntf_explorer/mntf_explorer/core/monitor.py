"""The collision monitor between the follower and ``cmd_vel`` (as Nav2's), without ROS.

A forward command is sent only if the arc it drives over ``horizon`` keeps ``margin`` more
than the body radius from every obstacle of the map, or only the body radius where the arc
stays within ``path_corridor`` of the path being followed (the path was planned with the
margin: a few centimetres of tracking error must not stop the robot in a doorway), or at least
does not come closer to an obstacle than the robot is now. When the pursuit point cuts a corner
of the path (it aims past a turn, across the inside of the bend) the path itself is followed,
slowly, with a short look-ahead; failing that the robot turns on the spot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from mntf_common.core.robot import ROBOT_RADIUS
from mntf_explorer.core.follower import PathFollower
from mntf_planner.core.clearance import ClearanceMap


@dataclass(frozen=True)
class MonitorOptions:
    robot_radius: float = ROBOT_RADIUS  # [m]
    margin: float = 0.05  # [m] clearance kept beyond the body radius
    horizon: float = 0.8  # [s] how far ahead the commanded arc is checked
    path_corridor: float = 0.10  # [m] within this of the path the body radius is enough
    corner_lookahead: float = 0.15  # [m] look-ahead where the normal one would cut a corner


def arc_clear(
    cmap: ClearanceMap,
    pose: tuple[float, float, float],
    vx: float,
    wz: float,
    opts: MonitorOptions,
    path: npt.NDArray[np.float64] | None = None,
) -> bool:
    """Whether the command (vx [m/s], wz [rad/s]) from ``pose`` passes the rule above."""
    # Samples at most half a cell apart along the arc: coarser ones step over the one cell,
    # right ahead, where the body no longer fits.
    length = abs(vx) * opts.horizon
    n = max(6, int(math.ceil(length / (0.5 * cmap.grid.resolution))))
    ts = np.linspace(opts.horizon / n, opts.horizon, n)
    x, y, yaw = pose
    if abs(wz) < 1e-6:
        px, py = x + vx * ts * math.cos(yaw), y + vx * ts * math.sin(yaw)
    else:
        rad = vx / wz
        px = x + rad * (np.sin(yaw + wz * ts) - math.sin(yaw))
        py = y - rad * (np.cos(yaw + wz * ts) - math.cos(yaw))
    pts = np.column_stack([px, py])
    clear = cmap.clearance_at(pts)
    need = opts.robot_radius + opts.margin
    if bool((clear >= need).all()):
        return True
    if path is not None and len(path) and bool((clear >= opts.robot_radius).all()):
        near = np.hypot(pts[:, None, 0] - path[None, :, 0], pts[:, None, 1] - path[None, :, 1]).min(axis=1)
        if bool(((clear >= need) | (near <= opts.path_corridor)).all()):
            return True
    now = float(cmap.clearance_at(np.array([[x, y]]))[0])
    return bool(clear.min() >= now)


def monitored_command(
    follower: PathFollower, pose: tuple[float, float, float], cmap: ClearanceMap | None, opts: MonitorOptions
) -> tuple[float, float, bool]:
    """(vx [m/s], wz [rad/s], done): the follower's command at ``pose`` after the monitor."""
    cmd = follower.command(*pose)
    vx, wz = float(cmd.vx), float(cmd.wz)
    if vx > 0 and cmap is not None and not arc_clear(cmap, pose, vx, wz, opts, follower.path):
        close = follower.command(*pose, lookahead=opts.corner_lookahead)
        vx, wz = 0.5 * float(close.vx), 0.5 * float(close.wz)
        if vx > 0 and not arc_clear(cmap, pose, vx, wz, opts, follower.path):
            vx = 0.0  # turn on the spot until the way ahead is clear
    return vx, wz, cmd.done
