"""Path following for the B1: pure pursuit on a polyline, with the B1's limits.

The B1 walks forwards best, so the follower turns towards a look-ahead point on the path
(pure pursuit: curvature ``2 sin(alpha) / L``) and slows down in sharp turns and near the goal;
it turns in place when the look-ahead point is far off the heading. Velocities respect the
limits in :class:`FollowerOptions`; the simulator or the robot applies acceleration limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class FollowerOptions:
    lookahead: float = 0.4  # [m] distance of the pursuit point along the path
    max_vx: float = 0.7  # [m/s]
    max_wz: float = 1.2  # [rad/s]
    goal_tolerance: float = 0.3  # [m]
    turn_in_place: float = 0.5  # [rad] heading error above which the robot only turns
    slow_radius: float = 0.8  # [m] slow down within this distance of the goal


@dataclass(frozen=True)
class FollowCommand:
    vx: float  # [m/s]
    wz: float  # [rad/s]
    done: bool
    progress: int  # index of the path vertex reached


class PathFollower:
    def __init__(self, path: npt.NDArray[np.float64], opts: FollowerOptions) -> None:
        pts = np.asarray(path, dtype=float).reshape(-1, 2)
        if len(pts) == 0:
            raise ValueError("cannot follow an empty path")
        # Pure pursuit wants a dense path: resample every 5 cm.
        seg = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        n = max(2, int(np.ceil(s[-1] / 0.05)) + 1)
        q = np.linspace(0.0, s[-1], n)
        self.path = np.column_stack([np.interp(q, s, pts[:, 0]), np.interp(q, s, pts[:, 1])])
        self.opts = opts
        self._i = 0

    def _lookahead_point(self, x: float, y: float, lookahead: float) -> tuple[npt.NDArray[np.float64], int]:
        p = self.path
        # Advance the progress index to the nearest vertex ahead (never backwards).
        window = p[self._i : min(len(p), self._i + 40)]
        d = np.hypot(window[:, 0] - x, window[:, 1] - y)
        self._i += int(np.argmin(d))
        for j in range(self._i, len(p)):
            if math.hypot(p[j, 0] - x, p[j, 1] - y) >= lookahead:
                return p[j], j
        return p[-1], len(p) - 1

    def command(self, x: float, y: float, yaw: float, lookahead: float | None = None) -> FollowCommand:
        """The command at pose (x, y [m], yaw [rad]); ``lookahead`` [m] overrides the option's."""
        o = self.opts
        goal = self.path[-1]
        dist_goal = math.hypot(goal[0] - x, goal[1] - y)
        if dist_goal <= o.goal_tolerance:
            return FollowCommand(0.0, 0.0, True, len(self.path) - 1)
        target, _ = self._lookahead_point(x, y, o.lookahead if lookahead is None else lookahead)
        alpha = math.atan2(target[1] - y, target[0] - x) - yaw
        alpha = math.atan2(math.sin(alpha), math.cos(alpha))
        if abs(alpha) > o.turn_in_place:
            return FollowCommand(0.0, math.copysign(o.max_wz, alpha), False, self._i)
        ld = max(math.hypot(target[0] - x, target[1] - y), 1e-3)
        vx = o.max_vx * max(0.2, math.cos(alpha)) * min(1.0, max(dist_goal / o.slow_radius, 0.25))
        wz = vx * 2.0 * math.sin(alpha) / ld
        if abs(wz) > o.max_wz:
            vx *= o.max_wz / abs(wz)
            wz = math.copysign(o.max_wz, wz)
        return FollowCommand(vx, wz, False, self._i)

    def tangent(self) -> float:
        """[rad] the path's direction at the vertex reached (over the next 10 cm)."""
        p = self.path
        i = min(self._i, len(p) - 2) if len(p) > 1 else 0
        j = min(i + 2, len(p) - 1)
        if j <= i:
            return 0.0
        return math.atan2(p[j, 1] - p[i, 1], p[j, 0] - p[i, 0])
