"""Nav2's ComputePathToPose action served by the planner, driven by an rclpy ActionClient.

map_publisher and planner (FMM mode, so no training is needed) run as separate processes on a
generated 40-room building; the client sends goals the way nav2_simple_commander does: a route
between two free places, a goal in a wall, an unknown planner_id, a non-finite goal (rejected),
a goal from the robot's tf pose (use_start false) before and after a localization publishes it,
and a long route cancelled while it is planned.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pytest
from conftest import generated_world, solvable_pairs

pytestmark = pytest.mark.ros


def _wall(world_yaml: Any) -> tuple[float, float]:
    from mntf_common.core.world import load_world

    g = load_world(world_yaml).grid
    r, c = np.argwhere(g.data == 100)[len(np.argwhere(g.data == 100)) // 2]
    return g.origin_x + (c + 0.5) * g.resolution, g.origin_y + (r + 0.5) * g.resolution


def test_compute_path_to_pose_like_nav2(launch_stack, ros_node, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import rclpy
    from action_msgs.msg import GoalStatus
    from nav2_msgs.action import ComputePathToPose
    from rclpy.action import ActionClient
    from ros_helpers import pose_stamped
    from tf2_msgs.msg import TFMessage

    from mntf_common.conversions import transform_to_msg
    from mntf_common.core.transforms import Planar
    from mntf_common.tf import TF_QOS

    world = generated_world(tmp_path, "big", rooms=40, seed=1)
    pairs = solvable_pairs(world, 6)
    launch_stack(("map_publisher", "planner"), world=str(world), overrides={"planner": {"mode": "fmm"}})
    client = ActionClient(ros_node, ComputePathToPose, "/mntf/compute_path_to_pose")
    assert client.wait_for_server(timeout_sec=60.0), "no compute_path_to_pose server"

    def wait(fut: Any, timeout: float = 60.0) -> Any:
        end = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < end:
            rclpy.spin_once(ros_node, timeout_sec=0.05)
        assert fut.done(), "no answer"
        return fut.result()

    def goal(to: tuple[float, float], start: tuple[float, float] | None = None, planner_id: str = "") -> Any:
        g = ComputePathToPose.Goal(goal=pose_stamped(*to), planner_id=planner_id, use_start=start is not None)
        if start is not None:
            g.start = pose_stamped(*start)
        return g

    def run(g: Any) -> tuple[int, Any]:
        handle = wait(client.send_goal_async(g))
        assert handle.accepted
        res = wait(handle.get_result_async())
        return res.status, res.result

    # The map reaches the planner a moment after it starts: retry the first route until then.
    a, b, length = pairs[-1]
    end = time.monotonic() + 60
    status, result = run(goal(b, start=a))
    while result.error_code == ComputePathToPose.Result.INVALID_PLANNER and time.monotonic() < end:
        time.sleep(0.5)
        status, result = run(goal(b, start=a))
    assert status == GoalStatus.STATUS_SUCCEEDED, (result.error_code, result.error_msg)
    assert result.error_code == ComputePathToPose.Result.NONE and len(result.path.poses) >= 2
    first, last = result.path.poses[0].pose.position, result.path.poses[-1].pose.position
    assert math.dist((first.x, first.y), a) < 0.1 and math.dist((last.x, last.y), b) < 0.1
    assert result.path.header.frame_id == "map"
    assert result.planning_time.sec > 0 or result.planning_time.nanosec > 0
    # Nav2's default behaviour tree names its planner GridBased: served.
    assert run(goal(b, start=a, planner_id="GridBased"))[0] == GoalStatus.STATUS_SUCCEEDED

    status, result = run(goal(_wall(world), start=a))
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == ComputePathToPose.Result.GOAL_OCCUPIED, (result.error_code, result.error_msg)
    status, result = run(goal(b, start=a, planner_id="Bogus"))
    assert (status, result.error_code) == (GoalStatus.STATUS_ABORTED, ComputePathToPose.Result.INVALID_PLANNER)
    assert "Bogus" in result.error_msg

    handle = wait(client.send_goal_async(goal((float("nan"), 0.0), start=a)))
    assert not handle.accepted

    # use_start false: the robot's pose from tf, TF_ERROR while nothing publishes it.
    status, result = run(goal(b))
    assert (status, result.error_code) == (GoalStatus.STATUS_ABORTED, ComputePathToPose.Result.TF_ERROR)
    pub = ros_node.create_publisher(TFMessage, "/tf", TF_QOS)

    def localize() -> None:
        stamp = ros_node.get_clock().now().to_msg()
        pub.publish(
            TFMessage(
                transforms=[
                    transform_to_msg("map", "odom", stamp, Planar(a[0] - 1.0, a[1], 0.0, 0.0)),
                    transform_to_msg("odom", "base_link", stamp, Planar(1.0, 0.0, 0.0, 0.0)),
                ]
            )
        )

    end = time.monotonic() + 30
    while time.monotonic() < end:
        localize()
        handle = wait(client.send_goal_async(goal(b)))
        res = wait(handle.get_result_async())
        if res.status == GoalStatus.STATUS_SUCCEEDED:
            break
    assert res.status == GoalStatus.STATUS_SUCCEEDED, (res.result.error_code, res.result.error_msg)
    p0 = res.result.path.poses[0].pose.position
    assert math.dist((p0.x, p0.y), a) < 0.1  # map->odom->base_link composed: the robot is at a

    # A long route, cancelled right after it is accepted: the planner answers the cancel while
    # the route is computed on its own thread, and drops the result.
    far_a, far_b, _ = pairs[0]
    handle = wait(client.send_goal_async(goal(far_b, start=far_a)))
    cancel = wait(handle.cancel_goal_async())
    assert len(cancel.goals_canceling) == 1, cancel.return_code
    res = wait(handle.get_result_async())
    assert res.status == GoalStatus.STATUS_CANCELED, res.result.error_msg
