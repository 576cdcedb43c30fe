"""Pause and resume the explorer by service while it drives (issue: exploration).

The simulator, mapper, segmenter, planner and explorer run as separate processes over DDS on a
small generated building. Once the robot is under way, ``/mntf/pause`` must stop it (status
PAUSED, the body still) and ``/mntf/resume`` must set it going again; a second ``resume`` is
refused with a message.
"""

from __future__ import annotations

import math
import time

import pytest
from conftest import generated_world

pytestmark = pytest.mark.ros


def test_pause_and_resume_by_service(launch_stack, ros_node, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import rclpy
    from nav_msgs.msg import Odometry
    from std_srvs.srv import Trigger

    from mntf_common.qos import RELIABLE, SERVICE
    from mntf_msgs.msg import ExplorationStatus

    world = generated_world(tmp_path, "house", 3, 1)
    launch_stack(
        ("simulator", "occupancy_mapper", "room_segmenter", "planner", "explorer"),
        world=str(world),
        use_sim_time=True,
        overrides={
            "simulator": {"use_sim_time": "false", "publish_clock": "true", "cmd_timeout": "0.3"},
            "planner": {"mode": "fmm"},
        },
    )
    status: list[ExplorationStatus] = []
    poses: list[tuple[float, float, float]] = []
    ros_node.create_subscription(ExplorationStatus, "/mntf/exploration_status", status.append, RELIABLE)
    ros_node.create_subscription(
        Odometry,
        "/sim/ground_truth",
        lambda m: poses.append((time.monotonic(), m.pose.pose.position.x, m.pose.pose.position.y)),
        RELIABLE,
    )
    pause = ros_node.create_client(Trigger, "/mntf/pause", qos_profile=SERVICE)
    resume = ros_node.create_client(Trigger, "/mntf/resume", qos_profile=SERVICE)

    def spin(seconds: float, until=lambda: False) -> bool:  # type: ignore[no-untyped-def]
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(ros_node, timeout_sec=0.05)
            if until():
                return True
        return False

    def call(client) -> Trigger.Response:  # type: ignore[no-untyped-def]
        assert client.wait_for_service(timeout_sec=30.0)
        fut = client.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(ros_node, fut, timeout_sec=10.0)
        assert fut.done()
        return fut.result()

    def travelled(since: float) -> float:
        pts = [(x, y) for t, x, y in poses if t >= since]
        return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(pts, pts[1:], strict=False))

    t0 = time.monotonic()
    assert spin(120.0, lambda: travelled(t0) > 0.5), "the robot never got going"
    # Status comes at 1 Hz and its subscription may match after the odometry's on a loaded machine.
    assert spin(10.0, lambda: bool(status)), "no exploration status"
    assert status and status[-1].state in (ExplorationStatus.STATE_EXPLORING, ExplorationStatus.STATE_BACKTRACKING)

    r = call(pause)
    assert r.success, r.message
    assert spin(5.0, lambda: status[-1].state == ExplorationStatus.STATE_PAUSED)
    spin(1.5)  # the body comes to rest
    still = time.monotonic()
    spin(4.0)
    assert travelled(still) < 0.05, "the robot kept moving while paused"
    assert status[-1].state == ExplorationStatus.STATE_PAUSED

    r = call(resume)
    assert r.success, r.message
    moving = time.monotonic()
    assert spin(60.0, lambda: travelled(moving) > 0.3), "the robot did not set off again"
    assert spin(5.0, lambda: status[-1].state != ExplorationStatus.STATE_PAUSED)  # status at 1 Hz
    r = call(resume)
    assert not r.success and "not paused" in r.message
