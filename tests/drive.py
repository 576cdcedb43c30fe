"""Drive the simulated robot in tests: grid planner + pure pursuit on the simulator's ground truth."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import rclpy

from mntf_common.core.grid import GridMap
from mntf_explorer.core.follower import FollowerOptions, PathFollower
from mntf_planner.core.planner import Planner, PlannerOptions


class Driver:
    def __init__(self, node: Any, grid: GridMap, supervisor: Any = None, radius: float = 0.45) -> None:
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry

        from mntf_common.conversions import yaw_from_quaternion
        from mntf_common.qos import RELIABLE

        self.node = node
        self.supervisor = supervisor
        self.planner = Planner(PlannerOptions(robot_radius=radius))
        self.planner.set_map(grid)
        self.pose: tuple[float, float, float] | None = None
        self._Twist = Twist

        def on_truth(m: Any) -> None:
            p = m.pose.pose
            self.pose = (p.position.x, p.position.y, yaw_from_quaternion(p.orientation))

        node.create_subscription(Odometry, "/sim/ground_truth", on_truth, RELIABLE)
        self.pub = node.create_publisher(Twist, "/cmd_vel", RELIABLE)

    def wait_pose(self, timeout: float = 30.0) -> tuple[float, float, float]:
        end = time.monotonic() + timeout
        while self.pose is None:
            assert time.monotonic() < end, "no ground truth from the simulator"
            rclpy.spin_once(self.node, timeout_sec=0.1)
        return self.pose

    def go(self, goal: tuple[float, float], timeout: float = 90.0) -> bool:
        x, y, _ = self.wait_pose()
        path = self.planner.plan((x, y), goal).points
        follower = PathFollower(path, FollowerOptions(max_vx=0.9))
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.02)
            if self.supervisor is not None:
                self.supervisor.check()
            assert self.pose is not None
            cmd = follower.command(*self.pose)
            t = self._Twist()
            t.linear.x, t.angular.z = cmd.vx, cmd.wz
            self.pub.publish(t)
            if cmd.done:
                self.pub.publish(self._Twist())
                return True
        self.pub.publish(self._Twist())
        return False

    def far_goals(self, n: int, seed: int, min_dist: float = 5.0) -> list[tuple[float, float]]:
        cm = self.planner.clearance()
        cells = np.argwhere(cm.safe)
        rng = np.random.default_rng(seed)
        goals: list[tuple[float, float]] = []
        last = self.wait_pose()[:2]
        while len(goals) < n:
            g = tuple(float(v) for v in cm.grid.cell_to_world(*cells[rng.integers(len(cells))]))
            if math.hypot(g[0] - last[0], g[1] - last[1]) >= min_dist:
                try:
                    self.planner.plan(last, g)  # type: ignore[arg-type]
                except Exception:  # noqa: BLE001 - unreachable pocket: draw again
                    continue
                goals.append(g)  # type: ignore[arg-type]
                last = g
        return goals
