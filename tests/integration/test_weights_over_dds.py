"""Trainer and planner with nothing in common but the DDS domain: the trainer writes no file
at all (no model_dir), the planner fetches every network's weights with get_weights, checks
their digest, keeps them in its own directory and plans on them (paper Sec. IV.D)."""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

import pytest
from conftest import solvable_pairs
from ros_helpers import call, pose_stamped, wait_for_service

pytestmark = pytest.mark.ros


def test_the_planner_plans_on_weights_it_fetched_over_dds(launch_stack, ros_node, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    import rclpy

    from mntf_bringup import paths
    from mntf_common.qos import RELIABLE, SERVICE
    from mntf_msgs.msg import SubnetworkStatus, SubnetworkStatusArray
    from mntf_msgs.srv import GetWeights, PlanPath

    world = paths.default_world()
    received = tmp_path / "planner_weights"
    stack = launch_stack(
        ("map_publisher", "room_segmenter", "trainer", "planner"),
        world=str(world),
        overrides={
            "trainer": {"iterations": "120", "time_budget": "3.0", "slice_seconds": "0.5"},
            "planner": {"weights_dir": str(received), "rebuild_period": "0.5"},
        },
    )
    statuses: list = []
    ros_node.create_subscription(SubnetworkStatusArray, "/mntf/subnetwork_status", statuses.append, RELIABLE)
    deadline = time.monotonic() + 240
    done = False
    while time.monotonic() < deadline and not done:
        rclpy.spin_once(ros_node, timeout_sec=0.1)
        stack.supervisor.check()
        if statuses and statuses[-1].subnetworks:
            done = all(s.state == SubnetworkStatus.STATE_TRAINED and s.weights_sha256 for s in statuses[-1].subnetworks)
    assert done, [(s.id, s.state, s.weights_sha256) for s in statuses[-1].subnetworks] if statuses else "no status"
    last = {s.id: s.weights_sha256 for s in statuses[-1].subnetworks}
    assert len(last) >= 3 and not any(s.checkpoint for s in statuses[-1].subnetworks)

    # What get_weights serves is what the status names.
    client = ros_node.create_client(GetWeights, "/mntf/get_weights", qos_profile=SERVICE)
    wait_for_service(client, supervisor=stack.supervisor)
    nid = min(last)
    answer = call(ros_node, client, GetWeights.Request(subnetwork_id=nid))
    data = answer.checkpoint.tobytes()
    assert answer.success and answer.subnetwork_id == nid
    assert hashlib.sha256(data).hexdigest() == answer.sha256 == last[nid]
    unknown = call(ros_node, client, GetWeights.Request(subnetwork_id=9999))
    assert not unknown.success and unknown.error_code == GetWeights.Response.UNKNOWN_SUBNETWORK

    # The planner holds every network's weights, byte for byte, in its own directory.
    def held() -> dict[int, str]:
        return {
            int(p.stem.split("_")[1]): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in received.glob("subnetwork_*.safetensors")
        }

    end = time.monotonic() + 60
    while time.monotonic() < end and held() != last:
        rclpy.spin_once(ros_node, timeout_sec=0.2)
        stack.supervisor.check()
    assert held() == last
    # No out: the trainer wrote no checkpoint; the planner's are the only ones.
    assert {p.parent for p in tmp_path.rglob("*.safetensors")} == {received}

    # ... and plans on them: a route across rooms rolled out by the networks.
    (start, goal, _length) = solvable_pairs(world, 1)[0]
    plan = ros_node.create_client(PlanPath, "/mntf/plan_path", qos_profile=SERVICE)
    wait_for_service(plan, supervisor=stack.supervisor)
    req = PlanPath.Request(start=pose_stamped(*start), goal=pose_stamped(*goal), timeout=10.0)
    end = time.monotonic() + 60
    res = call(ros_node, plan, req)
    while time.monotonic() < end and not (res.error_code == 0 and res.planner.startswith("mntf")):
        rclpy.spin_once(ros_node, timeout_sec=0.5)
        res = call(ros_node, plan, req)
    assert res.error_code == 0 and res.planner.startswith("mntf"), (res.error_code, res.error_msg, res.planner)
    assert len(res.room_sequence) >= 2 and len(res.fallback_segments) < res.segment_count
