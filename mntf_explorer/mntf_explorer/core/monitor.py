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
- **blocked**: otherwise; the robot turns on the spot until the way ahead passes.

The arc is checked on every cell it passes through (:func:`swept_clearance` on samples
``sample_step`` of a cell apart): the body moves a centimetre per simulator or controller
step, so an arc that clips the corner of a cell by a centimetre puts the body there, while
samples half a cell apart step over that cell.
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
    sample_step: float = 0.1  # [cells] spacing of the arc's samples


def swept_clearance(cmap: ClearanceMap, points: npt.NDArray[np.float64], half: float) -> npt.NDArray[np.float64]:
    """[m] per point, the least clearance of the cells within ``half`` [m] of it (max norm):
    the cells holding the corners of the square of that half-width around it, while ``half``
    is under half a cell. Points ``2 * half`` apart along a line cover every cell the line
    passes through, also one whose corner it clips, which the points' own cells miss."""
    out = cmap.clearance_at(points)
    for dx, dy in ((-half, -half), (-half, half), (half, -half), (half, half)):
        out = np.minimum(out, cmap.clearance_at(points + np.array([dx, dy])))
    return out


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
    clear = swept_clearance(cmap, np.vstack([[x, y], pts]), 0.5 * opts.sample_step * cmap.grid.resolution)[1:]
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
    if vx > 0 and arc_verdict(cmap, pose, vx, wz, opts, follower.path) == Verdict.BLOCKED:
        vx = 0.0  # turn on the spot until the way ahead passes
    return vx, wz, cmd.done
