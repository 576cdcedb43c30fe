#!/usr/bin/env python3
"""Record bags/sample_default: the simulated B1 driving through several rooms of the bundled world.

Starts the simulator (2 deg azimuth step, real-time factor 2, /clock) and the recorder
(zstd-compressed MCAP, use_sim_time) through the product's launcher, then drives the robot
from room to room with the grid planner and the pure-pursuit follower, using the simulator's
ground truth. Run it with the workspace sourced:  python scripts/make_sample_bag.py
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "bags" / "sample_default"))
    ap.add_argument("--goals", type=int, default=3)
    ap.add_argument("--seed", type=int, default=5)
    args = ap.parse_args()

    from mntf_bringup import paths
    from mntf_bringup.launcher import Launch, LaunchOptions
    from mntf_common.core.world import load_world
    from mntf_explorer.core.follower import FollowerOptions, PathFollower
    from mntf_planner.core.planner import Planner, PlannerOptions
    from mntf_planner.errors import PlanningError

    out = Path(args.out)
    if out.exists():
        shutil.rmtree(out)
    world = str(paths.default_world())
    grid = load_world(world).grid
    planner = Planner(PlannerOptions(robot_radius=0.45))
    planner.set_map(grid)
    cells = np.argwhere(planner.clearance().safe)
    rng = np.random.default_rng(args.seed)
    topics = "['/lidar_points','/odom','/tf','/tf_static','/clock','/sim/ground_truth','/sim/status']"
    opts = LaunchOptions(
        nodes=("simulator", "recorder"),
        world=world,
        use_sim_time=True,
        overrides={
            "simulator": {
                "azimuth_step_deg": "2.0",
                "real_time_factor": "2.0",
                "publish_clock": "true",
                "odom_origin_at_start": "false",
            },
            "recorder": {"output": str(out), "topics": topics, "compress": "true"},
        },
        echo=False,
        log_dir=str(out.parent / "sample_logs"),
    )
    launch = Launch(opts)
    os.environ.update({k: launch.env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry

    from mntf_common.conversions import yaw_from_quaternion
    from mntf_common.qos import RELIABLE

    with launch:
        rclpy.init()
        node = rclpy.create_node("sample_driver")
        pose: list[tuple[float, float, float]] = []
        node.create_subscription(
            Odometry,
            "/sim/ground_truth",
            lambda m: pose.append(
                (m.pose.pose.position.x, m.pose.pose.position.y, yaw_from_quaternion(m.pose.pose.orientation))
            ),
            RELIABLE,
        )
        pub = node.create_publisher(Twist, "/cmd_vel", RELIABLE)
        deadline = time.monotonic() + 30
        while not pose and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        time.sleep(2.0)  # let the recorder discover every topic before the robot moves
        for k in range(args.goals):
            x, y, _ = pose[-1]
            path = None
            while path is None:
                g = grid.cell_to_world(*cells[rng.integers(len(cells))])
                if math.hypot(g[0] - x, g[1] - y) < 6.0:
                    continue
                try:
                    path = planner.plan((x, y), (float(g[0]), float(g[1]))).points
                except PlanningError:
                    continue
            follower = PathFollower(path, FollowerOptions(max_vx=0.9))
            t_end = time.monotonic() + 60
            while time.monotonic() < t_end:
                rclpy.spin_once(node, timeout_sec=0.02)
                cmd = follower.command(*pose[-1])
                twist = Twist()
                twist.linear.x, twist.angular.z = cmd.vx, cmd.wz
                pub.publish(twist)
                if cmd.done:
                    break
                launch.supervisor.check()
            print(f"goal {k + 1}/{args.goals} reached: ({g[0]:.1f}, {g[1]:.1f})", flush=True)
        pub.publish(Twist())
        node.destroy_node()
        rclpy.try_shutdown()
    size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    print(f"wrote {out} ({size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
