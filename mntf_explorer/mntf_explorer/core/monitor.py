"""The collision monitor between the follower and ``cmd_vel`` (as Nav2's), without ROS.

A forward command is checked over the arc it drives in ``horizon``:

- **clear**: the arc keeps ``margin`` more than the body radius from every obstacle of the
  map; the follower's command goes out as it is;
- **tight** (Nav2's slow-down zone): where it comes closer, the arc keeps the body radius and
  stays within ``path_corridor`` of the path being followed (the path was planned with the
  margin, or at the bare radius through a doorway that noisy jamb cells narrowed: a few
  centimetres of tracking error must not stop the robot there), or it does not come closer
  to an obstacle than the robot is now (and ends farther away when the robot is already
  within the body radius: sliding along a wall at the same clearance is no way out). The path
  is then followed with the short ``corner_lookahead`` (pure pursuit aiming past a bend cuts
  across its inside, towards the jamb) at no more than ``tight_speed``;
- **blocked**: otherwise. Both arcs of pure pursuit cut across the inside of a bend, which a
  path checked at the bare radius leaves no room for; the robot turns on the spot to the
  path's own direction and, once within ``align_tolerance`` of it, goes straight on at
  ``tight_speed`` if that passes. If nothing passes it stands (the explorer's stuck rule
  takes over).

The arc is sampled every ``sample_step`` of a cell: the body moves a centimetre or so per
simulator or controller step, so an arc that clips the corner of a cell by a centimetre puts
the body there, while samples half a cell apart step over that cell. A path the planner's
checker passed (samples a quarter cell apart) may clip such a corner itself; the explorer
drives paths that come within the margin along the middle of their passages
(``centre_if_tight``), which takes them off those corners.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from mntf_common.core.robot import ROBOT_RADIUS
from mntf_explorer.core.follower import PathFollower
from mntf_planner.core.clearance import ClearanceMap


class Verdict(IntEnum):
    """How a commanded arc passes the monitor (module docstring)."""

    CLEAR = 0
    TIGHT = 1
    BLOCKED = 2


@dataclass(frozen=True)
class MonitorOptions:
    robot_radius: float = ROBOT_RADIUS  # [m]
    margin: float = 0.05  # [m] clearance kept beyond the body radius
    horizon: float = 0.8  # [s] how far ahead the commanded arc is checked
    path_corridor: float = 0.10  # [m] within this of the path the body radius is enough
    corner_lookahead: float = 0.15  # [m] look-ahead where the arc passes within the margin
    tight_speed: float = 0.25  # [m/s] forward speed at most where the arc passes within the margin
    sample_step: float = 0.05  # [cells] spacing of the arc's samples
    align_tolerance: float = 0.1  # [rad] heading error to the path below which a blocked robot goes straight on


def arc_verdict(
    cmap: ClearanceMap,
    pose: tuple[float, float, float],
    vx: float,
    wz: float,
    opts: MonitorOptions,
    path: npt.NDArray[np.float64] | None = None,
) -> Verdict:
    """How the command (vx [m/s], wz [rad/s]) from ``pose`` passes the rules above."""
    length = abs(vx) * opts.horizon
    n = max(6, int(math.ceil(length / (opts.sample_step * cmap.grid.resolution))))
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
    low = clear < opts.robot_radius + opts.margin
    if not bool(low.any()):
        return Verdict.CLEAR
    if path is not None and len(path) and bool((clear >= opts.robot_radius).all()):
        # Only the stretch of path the arc can be near.
        reach = length + opts.path_corridor
        local = path[np.hypot(path[:, 0] - x, path[:, 1] - y) <= reach + 1e-9]
        if len(local):
            q = pts[low]
            near = np.hypot(q[:, None, 0] - local[None, :, 0], q[:, None, 1] - local[None, :, 1]).min(axis=1)
            if bool((near <= opts.path_corridor).all()):
                return Verdict.TIGHT
    now = float(cmap.clearance_at(np.array([[x, y]]))[0])
    if clear.min() >= now and (now >= opts.robot_radius or clear[-1] > now):
        return Verdict.TIGHT
    return Verdict.BLOCKED


def monitored_command(
    follower: PathFollower, pose: tuple[float, float, float], cmap: ClearanceMap | None, opts: MonitorOptions
) -> tuple[float, float, bool]:
    """(vx [m/s], wz [rad/s], done): the follower's command at ``pose`` after the monitor."""
    cmd = follower.command(*pose)
    vx, wz = float(cmd.vx), float(cmd.wz)
    if vx <= 0 or cmap is None or arc_verdict(cmap, pose, vx, wz, opts, follower.path) == Verdict.CLEAR:
        return vx, wz, cmd.done
    close = follower.command(*pose, lookahead=opts.corner_lookahead)
    vx, wz = float(close.vx), float(close.wz)
    if vx > opts.tight_speed:
        # The same arc, slower: pure pursuit's curvature does not depend on the speed.
        wz *= opts.tight_speed / vx
        vx = opts.tight_speed
    if vx <= 0 or arc_verdict(cmap, pose, vx, wz, opts, follower.path) != Verdict.BLOCKED:
        return vx, wz, cmd.done
    # Both arcs cut across the inside of a bend. Along the path's own direction, then: turn on
    # the spot to it, and go straight on when that passes (a path checked at the bare radius
    # leaves no room for an arc of pure pursuit, but the path itself passed the check).
    err = math.atan2(math.sin(follower.tangent() - pose[2]), math.cos(follower.tangent() - pose[2]))
    turn = math.copysign(min(follower.opts.max_wz, 2.0 * abs(err)), err)
    if abs(err) > opts.align_tolerance:
        return 0.0, turn, cmd.done
    vx, wz = opts.tight_speed, turn * 0.5
    if arc_verdict(cmap, pose, vx, wz, opts, follower.path) == Verdict.BLOCKED:
        vx = 0.0  # nothing passes: the stuck rule of the explorer takes over
    return vx, wz, cmd.done
